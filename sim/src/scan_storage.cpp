// The storage stage of a scan: the blocks behind ScanArray (kept between scans, in 2 MB pages),
// ScanArray's members that allocate or free them, and the frame-ordered assembly of the scan's
// output (scan_storage.hpp).
#include "scan_storage.hpp"

#include <algorithm>
#include <array>
#include <limits>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <new>
#include <utility>

#include <sys/mman.h>

namespace lts::sim {

namespace {
// The kept blocks of scan storage (detail::scan_storage_allocate). Never destroyed, so a scan
// result that outlives other statics can still return its block; the system reclaims it at exit.
struct StorageCache {
  static constexpr std::size_t kMinBytes = std::size_t{16} << 20, kSlots = detail::kScanStorageKeptBlocks;
  std::mutex mutex;
  std::array<std::pair<void*, std::size_t>, kSlots> blocks{};
};
StorageCache& storage_cache() {
  static StorageCache* cache = new StorageCache;
  return *cache;
}

// Blocks of 16 MB and more: anonymous memory in whole 2 MB pages, aligned to 2 MB, with
// MADV_HUGEPAGE, so that the first write faults once per 2 MB instead of once per 4 KB.
constexpr std::size_t kHugePage = std::size_t{2} << 20;
void* map_huge(std::size_t bytes, std::size_t& granted_bytes) {
  const std::size_t size = (bytes + kHugePage - 1) / kHugePage * kHugePage;
  void* raw = mmap(nullptr, size + kHugePage, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (raw == MAP_FAILED) throw std::bad_alloc();
  // Trim to a 2 MB-aligned [p, p + size).
  const auto a = reinterpret_cast<std::uintptr_t>(raw);
  const std::uintptr_t p = (a + kHugePage - 1) / kHugePage * kHugePage;
  if (p > a) munmap(raw, p - a);
  if (const std::size_t tail = a + size + kHugePage - (p + size)) munmap(reinterpret_cast<void*>(p + size), tail);
  madvise(reinterpret_cast<void*>(p), size, MADV_HUGEPAGE);  // advice only: 4 KB pages where it is not taken
  granted_bytes = size;
  return reinterpret_cast<void*>(p);
}
}  // namespace

void* detail::scan_storage_allocate(std::size_t bytes, std::size_t& granted_bytes) {
  bytes = std::max<std::size_t>(bytes, 64);
  if (bytes >= StorageCache::kMinBytes) {
    // The smallest kept block that fits and wastes at most 3/4 of itself.
    StorageCache& c = storage_cache();
    const std::lock_guard lock(c.mutex);
    std::pair<void*, std::size_t>* best = nullptr;
    for (auto& b : c.blocks)
      if (b.first && b.second >= bytes && b.second / 4 <= bytes && (!best || b.second < best->second)) best = &b;
    if (best) {
      void* p = best->first;
      granted_bytes = best->second;
      *best = {nullptr, 0};
      return p;
    }
  }
  if (bytes >= StorageCache::kMinBytes) return map_huge(bytes, granted_bytes);
  granted_bytes = bytes;
  return ::operator new(bytes, std::align_val_t{64});
}

void detail::scan_storage_release(void* p, std::size_t bytes) noexcept {
  if (bytes >= StorageCache::kMinBytes) {
    StorageCache& c = storage_cache();
    const std::lock_guard lock(c.mutex);
    // Keep it in a free slot, or in place of a smaller kept block.
    auto* slot = &c.blocks[0];
    for (auto& b : c.blocks)
      if (!b.first || b.second < slot->second) slot = &b;
    if (!slot->first || slot->second < bytes) {
      std::swap(slot->first, p);
      std::swap(slot->second, bytes);
    }
  }
  if (!p) return;
  if (bytes >= StorageCache::kMinBytes) munmap(p, bytes);  // a map_huge block: `bytes` is its whole size
  else ::operator delete(p, std::align_val_t{64});  // unsized: clang before 19 declares no sized aligned delete by default
}

// ScanArray's members that take or return storage (simulator.hpp), for the element types the scan
// writes.
template <class T>
ScanArray<T>::ScanArray(const ScanArray& o) {
  assign(o);
}

template <class T>
ScanArray<T>& ScanArray<T>::operator=(const ScanArray& o) {
  if (this != &o) assign(o);
  return *this;
}

template <class T>
ScanArray<T>::~ScanArray() {
  release();
}

template <class T>
void ScanArray<T>::reserve(std::size_t n) {
  if (n <= capacity_) return;
  if (n > std::numeric_limits<std::size_t>::max() / sizeof(T)) throw std::bad_alloc();
  std::size_t granted = 0;
  T* p = static_cast<T*>(detail::scan_storage_allocate(n * sizeof(T), granted));
  if (size_) std::uninitialized_copy(data_, data_ + size_, p);
  const std::size_t keep = size_;
  release();
  data_ = p, capacity_ = granted / sizeof(T), bytes_ = granted, size_ = keep;
}

template <class T>
void ScanArray<T>::assign(const ScanArray& o) {
  release();
  if (!o.size_) return;
  std::size_t granted = 0;
  data_ = static_cast<T*>(detail::scan_storage_allocate(o.size_ * sizeof(T), granted));
  capacity_ = granted / sizeof(T);
  bytes_ = granted;
  size_ = o.size_;
  std::uninitialized_copy(o.data_, o.data_ + o.size_, data_);
}

template <class T>
void ScanArray<T>::release() noexcept {
  if (data_) detail::scan_storage_release(data_, bytes_);
  data_ = nullptr, size_ = capacity_ = bytes_ = 0;
}

template class ScanArray<Observation>;
template class ScanArray<double>;

namespace detail {

ScanOutput::Slot ScanOutput::append(FrameToken* token) {
  const FrameToken& t = *token;
  Slot slot{token, n_obs_, n_px_, n_pz_};
  if (sigma_) {
    if (t.sv.size() != t.obs.size() || t.sz.size() != t.obs.size())
      throw std::logic_error("scan: a frame's sigmas do not match its observations");
    result_.sigma_v_px.insert(result_.sigma_v_px.end(), t.sv.begin(), t.sv.end());
    result_.sigma_z_mm.insert(result_.sigma_z_mm.end(), t.sz.begin(), t.sz.end());
  }
  n_obs_ += t.obs.size(), n_px_ += t.px.size(), n_pz_ += t.pz.size();
  frame_start[t.fi + 1] = n_obs_;
  Metrics& mt = result_.metrics;
  mt.rays += t.rays;
  mt.refined_rays += t.refined_rays;
  mt.rolling_skew_max_mm = std::max(mt.rolling_skew_max_mm, t.rolling_skew_max_mm);
  mt.occluded_laser += t.occluded_laser;
  mt.occluded_camera += t.occluded_camera;
  mt.outside_view += t.outside_view;
  mt.out_of_focus += t.out_of_focus;
  return slot;
}

void ScanOutput::write(const Slot& slot) {
  const FrameToken& t = *slot.token;
  stream_copy(t.obs.data(), t.obs.size(), ScanArrayAccess::raw(result_.observations) + slot.obs);
  stream_copy(t.px.data(), t.px.size(), ScanArrayAccess::raw(px) + slot.px);
  stream_copy(t.pz.data(), t.pz.size(), ScanArrayAccess::raw(pz) + slot.pz);
}

void ScanOutput::finish() {
  ScanArrayAccess::set_size(result_.observations, n_obs_);
  ScanArrayAccess::set_size(px, n_px_);
  ScanArrayAccess::set_size(pz, n_pz_);
}

}  // namespace detail

}  // namespace lts::sim
