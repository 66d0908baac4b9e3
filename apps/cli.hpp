#pragma once
// The command-line parse the three programs share: --help printed on stdout (exit 0), a parse
// error said in one line on stderr, naming the program and --help (exit 2; docs/BAD_INPUTS.md).
#include <cstdio>
#include <optional>
#include <string>

#include <exception>

#include <CLI/CLI.hpp>

#include "lts/catalog/input_error.hpp"
#include "huge_pages.hpp"

namespace lts::apps {

// s on one line: line breaks as spaces, no trailing spaces (a message of a library or of CLI11).
inline std::string one_line(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

// Parses argv into app's options. Returns the exit status when the program is done (--help,
// --help-all, a bad command line), nothing when it is to go on.
inline std::optional<int> parse_command_line(CLI::App& app, int argc, char** argv, const char* program) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "%s: %s (see --help)\n", program, one_line(e.what()).c_str());
    return 2;
  }
  return std::nullopt;
}

// The options more than one program takes, each defined (name, help, check) once here; a program
// adds each where its --help lists it.
// lts-sim and lts-design: the memory bound, the catalogue, the threads, the progress bar.
inline void add_max_memory_option(CLI::App& app, std::string& max_memory) {
  app.add_option("--max-memory", max_memory, "refuse a scan estimated to need more, and stop a STEP/IGES tessellation "
                                             "that takes more (e.g. 4G; default: what is available)");
}
inline void add_catalog_and_threads_options(CLI::App& app, std::string& catalog_dir, int& threads) {
  app.add_option("--catalog", catalog_dir, "device catalogue folder (default: the built-in one)");
  app.add_option("--threads", threads, "worker threads (default: all cores)")->check(CLI::Range(0, 1024));
}
inline void add_quiet_flag(CLI::App& app, bool& quiet) { app.add_flag("-q,--quiet", quiet, "no progress bar"); }
// lts-calc and lts-design: the speckle's contrast (DESIGN.md "Stripe noise from physics").
inline void add_speckle_contrast_option(CLI::App& app, double& speckle_contrast) {
  app.add_option("--speckle-contrast", speckle_contrast, "speckle contrast C, 0..1 (default 1: fully developed)");
}

// main() of lts-sim and lts-design: large pages (huge_pages.hpp), then run; what escapes it said
// on stderr in one line after "program: ": a library's bad input (lts::InputError, whose message
// names the input; docs/ARCHITECTURE.md "Errors") exits 2, anything else exits 1 after
// other_label ("error: " or nothing).
inline int guarded_main(int argc, char** argv, const char* program, int (*run)(int, char**),
                        const char* other_label) {
  restart_with_huge_pages(argv);
  try {
    return run(argc, argv);
  } catch (const InputError& e) {
    std::fprintf(stderr, "%s: %s\n", program, e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s%s\n", program, other_label, e.what());
    return 1;
  }
}

}  // namespace lts::apps
