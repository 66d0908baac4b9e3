#pragma once
// File-name helpers shared by the CAD loader (sim/src/cad_import.cpp, in lts_sim) and the
// OpenCASCADE module (sim/cad/occt_reader.cpp, liblts_cad.so), which links no lts library: inline,
// and private to these two files (not in lts/sim/, so no other part of lts sees them).
#include <filesystem>
#include <string>

namespace lts::sim::cad_detail {

// ASCII lower case (file extensions and unit names; no locale).
inline std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c);
  return s;
}

// The extension that names the format, lower case: ".step" of "a.STEP.gz".
inline std::string format_extension(const std::filesystem::path& path) {
  std::filesystem::path p = path;
  if (lower(p.extension().string()) == ".gz") p = p.stem();
  return lower(p.extension().string());
}

inline bool is_step_ext(const std::string& e) { return e == ".step" || e == ".stp"; }
inline bool is_iges_ext(const std::string& e) { return e == ".iges" || e == ".igs"; }
// OpenCASCADE's own B-rep text (BRepTools::Write; Draw's save, as occt-misc's .rle files).
inline bool is_brep_ext(const std::string& e) { return e == ".brep" || e == ".brp" || e == ".rle"; }

}  // namespace lts::sim::cad_detail
