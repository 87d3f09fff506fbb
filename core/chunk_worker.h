#pragma once
// One worker thread that runs tasks in the order they were posted (the two
// HDF5 writers compress their chunks on one), and zlib's deflate as HDF5's
// deflate filter applies it.
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace iaknn {

// Runs posted tasks one at a time, in order, on its own thread. The first
// exception a task throws is kept and rethrown by the next waitFor() or
// finish(); later tasks still run (they only compress). The destructor
// finishes what is queued.
class SerialWorker {
 public:
  // max_queued: post() waits while this many tasks wait to start (0: no
  // bound), so a producer faster than the worker does not hold every input.
  explicit SerialWorker(std::size_t max_queued = 0);
  ~SerialWorker();
  SerialWorker(const SerialWorker&) = delete;
  SerialWorker& operator=(const SerialWorker&) = delete;

  // Queues a task; returns its ticket (0, 1, 2, ... in posting order).
  std::uint64_t post(std::function<void()> task);
  // Waits until the task with this ticket (and so every earlier one) has run.
  void waitFor(std::uint64_t ticket);
  // Waits for every task and stops the thread; post() must not follow.
  void finish();

 private:
  void run();
  void rethrowFailure();  // with mu_ held
  const std::size_t max_queued_;
  std::mutex mu_;
  std::condition_variable cv_work_, cv_done_;
  std::deque<std::function<void()>> queue_;
  std::uint64_t posted_ = 0, done_ = 0;
  bool closing_ = false;
  std::exception_ptr failure_;
  std::thread thread_;
};

// compress2 at `level` over `in`: the zlib stream HDF5's deflate filter
// stores for that chunk. Throws RuntimeFailure naming `what` on failure.
std::vector<std::uint8_t> deflateChunk(const std::uint8_t* in, std::size_t bytes, int level,
                                       const char* what);

}  // namespace iaknn
