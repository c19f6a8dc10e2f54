#pragma once
// Runs the online-DTW trackers of one frame on worker threads (tracker::StepExecutor).
// Persistent workers wait on an atomic epoch (C++20 atomic wait: a futex, no mutex); run()
// publishes the tasks, takes its own share on the calling thread and waits for the rest.
// Task i runs on thread (i mod threads); results are the same as sequential execution.
#include <atomic>
#include <thread>
#include <vector>

#include "tracker/tracker.hpp"

namespace tracker::io {

class ThreadPoolExecutor final : public StepExecutor {
 public:
  explicit ThreadPoolExecutor(int threads);  // threads >= 1, including the caller
  ~ThreadPoolExecutor() override;
  void run(int n, void (*task)(void*, int), void* ctx) noexcept override;
  int threads() const { return m_threads; }

 private:
  void worker(int index);
  int m_threads;
  std::vector<std::thread> m_workers;
  std::atomic<std::uint64_t> m_epoch{0};
  std::atomic<int> m_pending{0};
  std::atomic<bool> m_quit{false};
  void (*m_task)(void*, int) = nullptr;
  void* m_ctx = nullptr;
  int m_n = 0;
};

}  // namespace tracker::io
