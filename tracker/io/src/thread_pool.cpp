#include "tracker/io/thread_pool.hpp"

#include <algorithm>

namespace tracker::io {

ThreadPoolExecutor::ThreadPoolExecutor(int threads) : m_threads(std::max(1, threads)) {
  for (int i = 1; i < m_threads; ++i) m_workers.emplace_back([this, i] { worker(i); });
}

ThreadPoolExecutor::~ThreadPoolExecutor() {
  m_quit = true;
  m_epoch.fetch_add(1, std::memory_order_release);
  m_epoch.notify_all();
  for (auto& t : m_workers) t.join();
}

void ThreadPoolExecutor::worker(int index) {
  std::uint64_t seen = 0;
  while (true) {
    m_epoch.wait(seen, std::memory_order_acquire);
    seen = m_epoch.load(std::memory_order_acquire);
    if (m_quit) return;
    for (int i = index; i < m_n; i += m_threads) m_task(m_ctx, i);
    if (m_pending.fetch_sub(1, std::memory_order_acq_rel) == 1) m_pending.notify_one();
  }
}

void ThreadPoolExecutor::run(int n, void (*task)(void*, int), void* ctx) noexcept {
  if (m_threads == 1 || n <= 1) {
    for (int i = 0; i < n; ++i) task(ctx, i);
    return;
  }
  m_task = task;
  m_ctx = ctx;
  m_n = n;
  m_pending.store(m_threads - 1, std::memory_order_relaxed);
  m_epoch.fetch_add(1, std::memory_order_release);
  m_epoch.notify_all();
  for (int i = 0; i < n; i += m_threads) task(ctx, i);
  int left;
  while ((left = m_pending.load(std::memory_order_acquire)) != 0) m_pending.wait(left, std::memory_order_acquire);
}

}  // namespace tracker::io
