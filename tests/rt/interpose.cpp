// Interposes the C allocator and pthread_mutex_lock for the whole process (this executable's
// definitions take precedence over libc's for every shared library, FluidSynth and PortAudio
// included) and counts the calls made on a thread while it is marked as an audio thread.
#include "interpose.hpp"

#include <dlfcn.h>
#include <pthread.h>

#include <cstddef>

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);
}

namespace {
thread_local bool t_audio = false;
thread_local duet::rt::Counts t_counts;
using LockFn = int (*)(pthread_mutex_t*);
LockFn realLock() {
  static LockFn fn = reinterpret_cast<LockFn>(dlsym(RTLD_NEXT, "pthread_mutex_lock"));
  return fn;
}
// Resolve before any test marks a thread (dlsym may allocate).
const bool kResolved = realLock() != nullptr;
inline void countAlloc() {
  if (t_audio) ++t_counts.allocations;
}
}  // namespace

namespace duet::rt {
void beginAudioSection() {
  t_counts = {};
  t_audio = true;
}
Counts endAudioSection() {
  t_audio = false;
  return t_counts;
}
bool interposed() { return kResolved; }
}  // namespace duet::rt

extern "C" {
void* malloc(std::size_t n) {
  countAlloc();
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t s) {
  countAlloc();
  return __libc_calloc(n, s);
}
void* realloc(void* p, std::size_t n) {
  countAlloc();
  return __libc_realloc(p, n);
}
void free(void* p) {
  if (t_audio && p) ++t_counts.frees;
  __libc_free(p);
}
void* memalign(std::size_t a, std::size_t n) {
  countAlloc();
  return __libc_memalign(a, n);
}
void* aligned_alloc(std::size_t a, std::size_t n) {
  countAlloc();
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, std::size_t a, std::size_t n) {
  countAlloc();
  void* p = __libc_memalign(a, n);
  if (!p) return 12;  // ENOMEM
  *out = p;
  return 0;
}
int pthread_mutex_lock(pthread_mutex_t* m) {
  if (t_audio) ++t_counts.locks;
  return realLock()(m);
}
}
