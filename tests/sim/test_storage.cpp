// The scan storage behind ScanArray (detail::scan_storage_allocate / _release, private to lts_sim:
// sim/src/scan_storage.hpp, on test_sim's include path):
// big blocks come in whole, aligned 2 MB pages and are kept for the next scan; small ones are
// plain aligned allocations.
#include <cstdint>
#include <cstring>
#include <utility>
#include <vector>

#include <doctest/doctest.h>

#include "scan_storage.hpp"

using namespace lts;

TEST_CASE("scan storage: 16 MB and more in aligned 2 MB pages, writable to the end, kept for the next request") {
  constexpr std::size_t MB = std::size_t{1} << 20;
  const std::size_t asked = 20 * MB + 12345;  // not a multiple of 2 MB
  // Blocks kept from the scans of earlier tests in this process may serve the first requests (a
  // kept block up to 4 times the size asked): held, they leave the next request a fresh mapping.
  std::vector<std::pair<void*, std::size_t>> held;
  for (std::size_t i = 0; i < sim::detail::kScanStorageKeptBlocks; ++i) {
    std::size_t g = 0;
    held.emplace_back(sim::detail::scan_storage_allocate(asked, g), g);
  }
  std::size_t granted = 0;
  void* p = sim::detail::scan_storage_allocate(asked, granted);
  REQUIRE(p != nullptr);
  CHECK(reinterpret_cast<std::uintptr_t>(p) % (2 * MB) == 0);
  CHECK(granted % (2 * MB) == 0);
  CHECK(granted >= asked);
  CHECK(granted < asked + 2 * MB);  // rounded up to the next 2 MB, no more
  // Every byte granted is writable (a bad trim would fault here or in the next mapping).
  std::memset(p, 0xA5, granted);
  CHECK(static_cast<unsigned char*>(p)[granted - 1] == 0xA5);
  sim::detail::scan_storage_release(p, granted);

  // The freed block is handed to the next request it fits.
  std::size_t granted2 = 0;
  void* q = sim::detail::scan_storage_allocate(granted, granted2);
  CHECK(q == p);
  CHECK(granted2 == granted);
  CHECK(static_cast<unsigned char*>(q)[granted2 - 1] == 0xA5);  // its pages stay mapped, contents and all
  sim::detail::scan_storage_release(q, granted2);
  for (const auto& [b, g] : held) sim::detail::scan_storage_release(b, g);

  // Small blocks: exactly the size asked, 64-byte aligned.
  std::size_t granted3 = 0;
  void* r = sim::detail::scan_storage_allocate(1000, granted3);
  CHECK(granted3 == 1000);
  CHECK(reinterpret_cast<std::uintptr_t>(r) % 64 == 0);
  std::memset(r, 0, granted3);
  sim::detail::scan_storage_release(r, granted3);
}
