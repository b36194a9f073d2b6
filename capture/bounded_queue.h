// A bounded multi-producer queue between pipeline stages. Producers never block: when
// the queue is full, TryPush refuses and the producer counts the frame as dropped, so
// a slow disk or detector shows up in the figures instead of stalling the cameras or
// losing frames unnoticed. Order is kept (FIFO).
#pragma once
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <mutex>
#include <optional>

namespace mocap::capture {

template <typename T>
class BoundedQueue {
 public:
  // Holds at most `max_items` items and `max_cost` total cost (bytes, say).
  BoundedQueue(size_t max_items, size_t max_cost) : max_items_(max_items), max_cost_(max_cost) {}

  // False (item untouched) when full or closed.
  bool TryPush(T&& item, size_t cost) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (closed_ || q_.size() >= max_items_ || (cost_ + cost > max_cost_ && !q_.empty()))
        return false;
      q_.push_back({std::move(item), cost});
      cost_ += cost;
      peak_items_ = std::max(peak_items_, q_.size());
    }
    cv_.notify_one();
    return true;
  }

  // Waits for room instead of refusing; false (item untouched) when closed or when
  // `give_up` (asked every 50 ms while waiting) says so.
  template <typename GiveUp>
  bool PushWaiting(T&& item, size_t cost, GiveUp give_up) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      const auto room = [&] { return closed_ || (q_.size() < max_items_ && (cost_ + cost <= max_cost_ || q_.empty())); };
      while (!room()) {
        space_.wait_for(lock, std::chrono::milliseconds(50), room);
        if (!room() && give_up()) return false;
      }
      if (closed_) return false;
      q_.push_back({std::move(item), cost});
      cost_ += cost;
      peak_items_ = std::max(peak_items_, q_.size());
    }
    cv_.notify_one();
    return true;
  }

  // Waits up to `timeout` for an item; nullopt on timeout or when closed and empty.
  std::optional<T> Pop(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait_for(lock, timeout, [&] { return !q_.empty() || closed_; });
    if (q_.empty()) return std::nullopt;
    Slot s = std::move(q_.front());
    q_.pop_front();
    cost_ -= s.cost;
    space_.notify_one();
    return std::move(s.item);
  }

  // No more pushes; Pop drains what is left, then returns nullopt.
  void Close() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      closed_ = true;
    }
    cv_.notify_all();
    space_.notify_all();
  }
  bool closed_and_empty() const {
    std::lock_guard<std::mutex> lock(mu_);
    return closed_ && q_.empty();
  }
  size_t size() const {
    std::lock_guard<std::mutex> lock(mu_);
    return q_.size();
  }
  size_t peak() const {
    std::lock_guard<std::mutex> lock(mu_);
    return peak_items_;
  }

 private:
  struct Slot {
    T item;
    size_t cost;
  };
  mutable std::mutex mu_;
  std::condition_variable cv_, space_;
  std::deque<Slot> q_;
  size_t max_items_, max_cost_, cost_ = 0, peak_items_ = 0;
  bool closed_ = false;
};

}  // namespace mocap::capture
