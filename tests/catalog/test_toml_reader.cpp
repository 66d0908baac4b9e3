// The shared checked TOML reader (lts::TomlTable, catalog/include/lts/catalog/toml_reader.hpp) and
// the one bad-input base (lts::InputError). Expected values by hand from the TOML text below.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "lts/catalog/catalog.hpp"
#include "lts/catalog/input_error.hpp"
#include "lts/catalog/toml_reader.hpp"

using namespace lts;

TEST_CASE("TomlTable: values carry their line, and the keys not taken come back in file order") {
  // Line 1 is the header; zeta (line 2) comes before alpha (line 4) in the file, after it in the
  // table's own (alphabetical) order.
  const toml::table root = toml::parse(std::string_view("[s]\nzeta = 1\nbeta = 2\nalpha = 3\n"), std::string_view("x.toml"));
  TomlTable t(*root["s"].as_table(), "x.toml");
  const toml::node* beta = t.take("beta");
  REQUIRE(beta != nullptr);
  CHECK(TomlTable::line(beta) == 3);
  CHECK(t.where(beta) == "x.toml:3: ");
  CHECK(t.where(nullptr) == "x.toml:1: ");  // no value: the table's line
  CHECK(t.take("missing") == nullptr);
  CHECK(t.peek("zeta") != nullptr);  // peek does not mark
  const auto unused = t.unused();
  REQUIRE(unused.size() == 2);
  CHECK(unused[0].first == "zeta");
  CHECK(TomlTable::line(unused[0].second) == 2);
  CHECK(unused[1].first == "alpha");
}

TEST_CASE("every library's bad-input exception is an lts::InputError (one catch in each main)") {
  bool caught = false;
  try {
    catalog::Catalog c;
    c.add_toml("cameras", "[[camera]]\nid = \"a\"\nnot_a_key = 1\n", "cams.toml");
  } catch (const InputError& e) {
    caught = std::string(e.what()).rfind("cams.toml:", 0) == 0;
  }
  CHECK(caught);
  caught = false;
  try {
    (void)catalog::Catalog::builtin().camera("no-such-camera");
  } catch (const InputError&) {
    caught = true;
  }
  CHECK(caught);
}

TEST_CASE("TomlTable's value checks: numbers (integer or float, finite, in range) and integers, as both readers use them") {
  const toml::table root = toml::parse(std::string_view("i = 3\nf = 2.5\nneg = -1.0\ninf = inf\nnan = nan\ns = \"x\"\n"
                                                        "big = 7\nb = true\n"),
                                       std::string_view("v.toml"));
  using C = TomlTable::Check;
  double v = -99;
  CHECK(TomlTable::number(*root.get("i"), 0, false, 10, v) == C::ok);
  CHECK(v == 3.0);  // an integer is a number
  CHECK(TomlTable::number(*root.get("f"), 0, true, 2.5, v) == C::ok);  // hi is inside
  CHECK(v == 2.5);
  CHECK(TomlTable::number(*root.get("neg"), 0, false, 10, v) == C::out_of_range);
  CHECK(v == -1.0);  // the value, for the message
  CHECK(TomlTable::number(*root.get("neg"), -1, false, 10, v) == C::ok);   // [lo, hi]: lo is inside
  CHECK(TomlTable::number(*root.get("neg"), -1, true, 10, v) == C::out_of_range);  // (lo, hi]: lo is not
  CHECK(TomlTable::number(*root.get("f"), 0, false, 2.4, v) == C::out_of_range);
  CHECK(TomlTable::number(*root.get("inf"), -INFINITY, false, INFINITY, v) == C::not_finite);
  CHECK(TomlTable::number(*root.get("nan"), -INFINITY, false, INFINITY, v) == C::not_finite);
  CHECK(TomlTable::number(*root.get("s"), 0, false, 10, v) == C::wrong_type);
  CHECK(TomlTable::number(*root.get("b"), 0, false, 10, v) == C::wrong_type);
  std::int64_t k = -99;
  CHECK(TomlTable::integer(*root.get("big"), 1, 7, k) == C::ok);
  CHECK(k == 7);
  CHECK(TomlTable::integer(*root.get("big"), 1, 6, k) == C::out_of_range);
  CHECK(TomlTable::integer(*root.get("big"), 8, 9, k) == C::out_of_range);
  CHECK(TomlTable::integer(*root.get("f"), 0, 10, k) == C::wrong_type);  // 2.5 is no integer
  CHECK(TomlTable::type_name(*root.get("f")) == "a float");
  CHECK(TomlTable::type_name(*root.get("s")) == "a string");
  CHECK(TomlTable::where("v.toml", root.get("f")) == "v.toml:2: ");
  CHECK(TomlTable::where("v.toml", nullptr) == "v.toml: ");
}
