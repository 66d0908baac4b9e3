#pragma once
// Large pages for the programs' heap (lts-sim, lts-design).
//
// A scan allocates and first writes a few hundred MB (the mesh, the BVH's inputs, the points, the
// metrics' arrays). On the virtual machines this project is built and run on, a 4 KB page fault
// costs about 10 us, so lts-sim's blade scene spent about 0.4 s of its 0.85 s in the kernel
// (docs/BENCHMARKS.md, "2026-12-12: simulator throughput against a bare Embree loop"). glibc's
// malloc backs its heap with 2 MB pages where the kernel allows it (transparent huge pages in
// "madvise" mode) only when the tunable
// glibc.malloc.hugetlb=1 is set at start-up (glibc 2.35 and later; older versions ignore it). So the
// program runs itself again, once, with that tunable added to GLIBC_TUNABLES, keeping every other
// tunable the user set. LTS_NO_HUGE_PAGES=1 in the environment turns this off; if the second start
// fails, the program goes on as it was started. It runs its own file by that file's path (not
// /proc/self/exe), so the process keeps its name (pgrep lts-sim, top and ps find it).
#include <cstdlib>
#include <string>

#include <unistd.h>

namespace lts::apps {

inline void restart_with_huge_pages(char** argv) {
  if (const char* off = std::getenv("LTS_NO_HUGE_PAGES"); off && *off && std::string(off) != "0") return;
  const char* current = std::getenv("GLIBC_TUNABLES");
  std::string tunables = current ? current : "";
  if (tunables.find("glibc.malloc.hugetlb") != std::string::npos) return;  // set already (by the user or by us)
  tunables += tunables.empty() ? "glibc.malloc.hugetlb=1" : ":glibc.malloc.hugetlb=1";
  if (setenv("GLIBC_TUNABLES", tunables.c_str(), 1) != 0) return;
  // The kernel names a process after the basename of the path it executes: /proc/self/exe would
  // name it "exe".
  char self[4096];
  const ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
  if (n > 0) {
    self[n] = 0;
    execv(self, argv);  // returns only on failure (e.g. the file was replaced: "... (deleted)")
  }
  if (current) setenv("GLIBC_TUNABLES", current, 1);
  else unsetenv("GLIBC_TUNABLES");
}

}  // namespace lts::apps
