#pragma once
// The checked TOML reader of the scene (sim/src/scene_reader.hpp, class Section) and of the
// catalogue (catalog/src/loader.cpp, class Entry): a table of one file that hands out its values
// key by key, knows each value's file and line, reports the keys nobody took (as pbrt-v4's
// ParameterDictionary::ReportUnused does), and makes the checks of a value both readers make (a
// number: integer or float, finite, in its range; an integer in its range). The wording of each
// reader's messages stays with that reader (users, docs/BAD_INPUTS.md and the tests know them):
// a check says what is wrong, the reader says it. Here, beside lts::InputError in the lowest
// library that reads files, so that sim can use it without an arrow upwards; toml++ is
// header-only and public with it (catalog links it PUBLIC).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <toml++/toml.h>

namespace lts {

class TomlTable {
 public:
  TomlTable(const toml::table& table, std::string file) : table_(&table), file_(std::move(file)) {}

  // The value of `key` (nullptr when absent), marked as used.
  const toml::node* take(std::string_view key) {
    if (std::find(used_.begin(), used_.end(), key) == used_.end()) used_.emplace_back(key);
    return table_->get(key);
  }
  // The value without marking it used (a check of another key's presence).
  const toml::node* peek(std::string_view key) const { return table_->get(key); }

  const toml::table& table() const { return *table_; }
  const std::string& file() const { return file_; }

  // The line of `node` in the file; 0 when unknown (a value made in code, or none).
  static int line(const toml::node* node) { return node ? static_cast<int>(node->source().begin.line) : 0; }
  // The line of `node`, else of the table.
  int line_or_table(const toml::node* node) const {
    const int l = line(node);
    return l > 0 ? l : line(table_);
  }
  // "file:line: " of `node` (the table's line when node has none), or "file: " when neither has one.
  std::string where(const toml::node* node) const { return where(file_, line(node) > 0 ? node : table_); }

  // "file:line: " of `node`, or "file: " when it has no line (none, or a value made in code).
  static std::string where(const std::string& file, const toml::node* node) {
    const int l = line(node);
    return l > 0 ? fmt::format("{}:{}: ", file, l) : fmt::format("{}: ", file);
  }

  // What a check found wrong with a value.
  enum class Check { ok, wrong_type, not_finite, out_of_range };
  // A number: a TOML integer or float (wrong_type otherwise), finite, in [lo, hi], or in
  // (lo, hi] when lo_open. v holds the value whenever it is a number (for the message).
  static Check number(const toml::node& n, double lo, bool lo_open, double hi, double& v) {
    if (!n.is_number()) return Check::wrong_type;
    v = *n.value<double>();
    if (!std::isfinite(v)) return Check::not_finite;
    return v < lo || v > hi || (lo_open && v == lo) ? Check::out_of_range : Check::ok;
  }
  // A TOML integer (wrong_type otherwise) in [lo, hi]; v holds it whenever it is an integer.
  static Check integer(const toml::node& n, std::int64_t lo, std::int64_t hi, std::int64_t& v) {
    if (!n.is_integer()) return Check::wrong_type;
    v = *n.value<std::int64_t>();
    return v < lo || v > hi ? Check::out_of_range : Check::ok;
  }
  // A value's type as messages name it: "a string", "an integer", ...
  static std::string type_name(const toml::node& n) {
    switch (n.type()) {
      case toml::node_type::string: return "a string";
      case toml::node_type::integer: return "an integer";
      case toml::node_type::floating_point: return "a float";
      case toml::node_type::boolean: return "a boolean";
      case toml::node_type::array: return "an array";
      case toml::node_type::table: return "a table";
      default: return "a date/time";
    }
  }

  // The keys no one took, in file order (ReportUnused): the reader turns the first into its
  // "unknown key" message.
  std::vector<std::pair<std::string, const toml::node*>> unused() const {
    std::vector<std::pair<std::string, const toml::node*>> out;
    for (const auto& [key, value] : *table_)
      if (std::find(used_.begin(), used_.end(), key.str()) == used_.end()) out.emplace_back(std::string(key.str()), &value);
    std::stable_sort(out.begin(), out.end(), [](const auto& a, const auto& b) {
      return line(a.second) < line(b.second);
    });
    return out;
  }

 private:
  const toml::table* table_;
  std::string file_;
  std::vector<std::string> used_;  // few keys a table: a vector beats a set
};

}  // namespace lts
