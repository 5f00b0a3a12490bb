#include "blender/internal/collapsed_tile_pool.h"

#include <mutex>
#include <vector>

namespace orthofuse {
namespace {

// cv::Mat's allocator hook (as OpenCV's own StdMatAllocator), with a free list of buffers of
// one size (the tile size of the first request; other sizes go to the heap). Never
// destroyed: a Mat may outlive every blender.
class RecyclingAllocator : public cv::MatAllocator {
 public:
  static constexpr size_t kMaxKeptBytes = size_t{64} << 20;

  cv::UMatData* allocate(int dims, const int* sizes, int type, void* data, size_t* step,
                         cv::AccessFlag, cv::UMatUsageFlags) const override {
    size_t total = CV_ELEM_SIZE(type);
    for (int i = dims - 1; i >= 0; --i) {
      if (step) {
        if (data && step[i] != cv::Mat::AUTO_STEP) {
          CV_Assert(total <= step[i]);
          total = step[i];
        } else {
          step[i] = total;
        }
      }
      total *= sizes[i];
    }
    uchar* buffer = static_cast<uchar*>(data);
    if (!buffer) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (size_ == 0) size_ = total;
      if (total == size_ && !free_.empty()) {
        buffer = free_.back();
        free_.pop_back();
      }
    }
    cv::UMatData* u = new cv::UMatData(this);
    u->data = u->origdata = buffer ? buffer : static_cast<uchar*>(cv::fastMalloc(total));
    u->size = total;
    if (data) u->flags |= cv::UMatData::USER_ALLOCATED;
    return u;
  }
  bool allocate(cv::UMatData* u, cv::AccessFlag, cv::UMatUsageFlags) const override { return u; }
  void deallocate(cv::UMatData* u) const override {
    if (!u) return;
    CV_Assert(u->urefcount == 0 && u->refcount == 0);
    if (!(u->flags & cv::UMatData::USER_ALLOCATED)) {
      bool kept = false;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (u->size == size_ && (free_.size() + 1) * size_ <= kMaxKeptBytes) {
          free_.push_back(u->origdata);
          kept = true;
        }
      }
      if (!kept) cv::fastFree(u->origdata);
      u->origdata = nullptr;
    }
    delete u;
  }
  size_t KeptBytes() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return free_.size() * size_;
  }

 private:
  mutable std::mutex mutex_;
  mutable size_t size_ = 0;
  mutable std::vector<uchar*> free_;
};

RecyclingAllocator* CollapsedTileAllocator() {
  static RecyclingAllocator* const allocator = new RecyclingAllocator();
  return allocator;
}

}  // namespace

cv::Mat NewCollapsedTile(int size) {
  cv::Mat bgra;
  bgra.allocator = CollapsedTileAllocator();
  bgra.create(size, size, CV_8UC4);
  return bgra;
}

size_t KeptCollapsedTileBytes() { return CollapsedTileAllocator()->KeptBytes(); }

}  // namespace orthofuse
