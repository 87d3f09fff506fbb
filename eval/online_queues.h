#pragma once
// The queues between the stages of the online loop (eval/online_run.cpp):
// the bounded step queue from the simulation thread to the model thread,
// and the model tasks the two threads share.
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <vector>

namespace iaknn::eval::online {

// A blocking FIFO of at most `capacity` items; close() wakes everybody and
// makes push() a no-op and pop() return a default item with stop set.
template <class T>
class BoundedQueue {
 public:
  explicit BoundedQueue(std::size_t capacity) : capacity_(capacity) {}
  // While the queue is full, `help` is offered the wait: it runs one task
  // and returns true, or returns false when there is none; then push()
  // sleeps until there is room or poke() says there may be work.
  template <class Help>
  void push(T item, Help&& help) {
    std::unique_lock<std::mutex> lock(mu_);
    while (!closed_ && q_.size() >= capacity_) {
      const std::uint64_t pokes = pokes_;
      lock.unlock();
      const bool ran = help();
      lock.lock();
      if (!ran && pokes == pokes_ && !closed_ && q_.size() >= capacity_) not_full_.wait(lock);
    }
    if (closed_) return;
    q_.push_back(std::move(item));
    not_empty_.notify_one();
  }
  // Wakes a push() waiting on a full queue, so that it can help.
  void poke() {
    std::lock_guard<std::mutex> lock(mu_);
    ++pokes_;
    not_full_.notify_all();
  }
  T pop() {
    std::unique_lock<std::mutex> lock(mu_);
    not_empty_.wait(lock, [&] { return closed_ || !q_.empty(); });
    if (q_.empty()) {
      T stop;
      stop.stop = true;
      return stop;
    }
    T item = std::move(q_.front());
    q_.pop_front();
    not_full_.notify_one();
    return item;
  }
  void close() {
    std::lock_guard<std::mutex> lock(mu_);
    closed_ = true;
    not_full_.notify_all();
    not_empty_.notify_all();
  }

 private:
  std::size_t capacity_;
  std::mutex mu_;
  std::condition_variable not_full_, not_empty_;
  std::deque<T> q_;
  std::uint64_t pokes_ = 0;
  bool closed_ = false;
};

// The model work of one prediction time, shared by the two threads of the
// loop: the model thread posts it and runs tasks from the front; the SUMO
// thread, whenever it would otherwise wait (a full queue, or the end of the
// simulation), takes tasks from the back. A task's output does not depend
// on the thread that runs it, so the sharing follows the load without
// touching the results: while SUMO sets the pace the models keep to one
// core, and while the models do, they get both.
class SharedTasks {
 public:
  // lane 0: the model thread, 1: the SUMO thread.
  using Task = std::function<void(int lane)>;

  // Model thread: makes the tasks available, calls `announce` (which wakes
  // the other thread), runs tasks until none is left, waits for those the
  // other thread took and rethrows the first failure.
  void run(std::vector<Task> tasks, const std::function<void()>& announce) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      tasks_ = std::move(tasks);
      front_ = 0;
      back_ = tasks_.size();
      done_ = 0;
      failure_ = nullptr;
    }
    cv_.notify_all();
    announce();
    while (runOne(true, 0)) {
    }
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait(lock, [&] { return done_ == tasks_.size(); });
    if (failure_) std::rethrow_exception(failure_);
  }
  // SUMO thread: runs the last task not yet taken; false when there is none.
  bool help() { return runOne(false, 1); }
  // SUMO thread, its simulation over: helps until close(), each task
  // through `help_one` (which calls help() and may time it).
  template <class HelpOne>
  void helpUntilClosed(HelpOne&& help_one) {
    while (true) {
      if (help_one()) continue;
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return closed_ || front_ < back_; });
      if (closed_) return;
    }
  }
  void close() {
    std::lock_guard<std::mutex> lock(mu_);
    closed_ = true;
    cv_.notify_all();
  }

 private:
  bool runOne(bool from_front, int lane) {
    std::unique_lock<std::mutex> lock(mu_);
    if (front_ >= back_) return false;
    const std::size_t i = from_front ? front_++ : --back_;
    lock.unlock();
    std::exception_ptr failure;
    try {
      tasks_[i](lane);
    } catch (...) {
      failure = std::current_exception();
    }
    lock.lock();
    if (failure && !failure_) failure_ = failure;
    ++done_;
    cv_.notify_all();
    return true;
  }
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<Task> tasks_;
  std::size_t front_ = 0, back_ = 0, done_ = 0;
  std::exception_ptr failure_;
  bool closed_ = false;
};

}  // namespace iaknn::eval::online
