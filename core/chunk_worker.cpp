#include "core/chunk_worker.h"

#include <zlib.h>

#include <string>

#include "core/error.h"

namespace iaknn {

SerialWorker::SerialWorker(std::size_t max_queued)
    : max_queued_(max_queued), thread_([this] { run(); }) {}

SerialWorker::~SerialWorker() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    closing_ = true;
  }
  cv_work_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void SerialWorker::run() {
  for (;;) {
    std::function<void()> task;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_work_.wait(lock, [&] { return closing_ || !queue_.empty(); });
      if (queue_.empty()) return;
      task = std::move(queue_.front());
      queue_.pop_front();
    }
    cv_done_.notify_all();  // room in the queue
    try {
      task();
    } catch (...) {
      std::lock_guard<std::mutex> lock(mu_);
      if (!failure_) failure_ = std::current_exception();
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      ++done_;
    }
    cv_done_.notify_all();
  }
}

std::uint64_t SerialWorker::post(std::function<void()> task) {
  std::uint64_t ticket;
  {
    std::unique_lock<std::mutex> lock(mu_);
    if (max_queued_ > 0) cv_done_.wait(lock, [&] { return queue_.size() < max_queued_; });
    queue_.push_back(std::move(task));
    ticket = posted_++;
  }
  cv_work_.notify_one();
  return ticket;
}

void SerialWorker::rethrowFailure() {
  if (failure_) std::rethrow_exception(failure_);
}

void SerialWorker::waitFor(std::uint64_t ticket) {
  std::unique_lock<std::mutex> lock(mu_);
  cv_done_.wait(lock, [&] { return done_ > ticket; });
  rethrowFailure();
}

void SerialWorker::finish() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    closing_ = true;
  }
  cv_work_.notify_all();
  if (thread_.joinable()) thread_.join();
  std::lock_guard<std::mutex> lock(mu_);
  rethrowFailure();
}

std::vector<std::uint8_t> deflateChunk(const std::uint8_t* in, std::size_t bytes, int level,
                                       const char* what) {
  uLongf size = compressBound(static_cast<uLong>(bytes));
  std::vector<std::uint8_t> out(size);
  if (compress2(out.data(), &size, in, static_cast<uLong>(bytes), level) != Z_OK) {
    throw RuntimeFailure(std::string("deflate failed for ") + what);
  }
  out.resize(size);
  out.shrink_to_fit();
  return out;
}

}  // namespace iaknn
