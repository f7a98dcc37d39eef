#include "common/command_line.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <utility>

namespace handoff {
namespace {
std::string shortest(double x) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", x);
  return text;
}
// "must be in [a, b]", or the one bound that is set
std::string range_text(const std::string& min, const std::string& max, bool has_min, bool has_max) {
  if (has_min && has_max) return "must be in [" + min + ", " + max + "]";
  return has_min ? "must be >= " + min : "must be <= " + max;
}
// A whole number in [min, max]; has_min / has_max: whether that bound is the caller's own.
std::optional<std::string> parse_whole(const char* v, int64_t min, int64_t max, bool has_min, bool has_max,
                                       int64_t* out) {
  char* end = nullptr;
  errno = 0;
  const long long x = std::strtoll(v, &end, 10);
  if (end == v || *end != '\0' || errno == ERANGE) return std::string("needs a whole number, got '") + v + "'";
  if (x < min || x > max) {
    // past a bound the caller did not set is past the destination type's range
    if ((x < min && !has_min) || (x > max && !has_max)) return std::string("is out of range, got ") + v;
    return range_text(std::to_string(min), std::to_string(max), has_min, has_max) + ", got " + v;
  }
  *out = x;
  return std::nullopt;
}
}  // namespace

CommandLine& CommandLine::add(std::string name, bool takes_value,
                              std::function<std::optional<std::string>(const char*)> store) {
  options_.push_back({std::move(name), takes_value, std::move(store)});
  return *this;
}

CommandLine& CommandLine::text(std::string name, std::string* out) {
  return add(std::move(name), true, [out](const char* v) -> std::optional<std::string> {
    *out = v;
    return std::nullopt;
  });
}

CommandLine& CommandLine::text(std::string name, std::optional<std::string>* out) {
  return add(std::move(name), true, [out](const char* v) -> std::optional<std::string> {
    *out = v;
    return std::nullopt;
  });
}

CommandLine& CommandLine::choice(std::string name, std::string* out, std::vector<std::string> allowed) {
  return add(std::move(name), true, [out, allowed = std::move(allowed)](const char* v) -> std::optional<std::string> {
    if (std::find(allowed.begin(), allowed.end(), v) == allowed.end()) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : " | ") + a;
      return "must be one of " + list + ", got '" + v + "'";
    }
    *out = v;
    return std::nullopt;
  });
}

CommandLine& CommandLine::number(std::string name, double* out, double min, double max) {
  return add(std::move(name), true, [out, min, max](const char* v) -> std::optional<std::string> {
    char* end = nullptr;
    const double x = std::strtod(v, &end);
    if (end == v || *end != '\0' || !std::isfinite(x)) return std::string("needs a number, got '") + v + "'";
    if (x < min || x > max) {
      return range_text(shortest(min), shortest(max), std::isfinite(min), std::isfinite(max)) + ", got " + v;
    }
    *out = x;
    return std::nullopt;
  });
}

CommandLine& CommandLine::integer(std::string name, int64_t* out, int64_t min, int64_t max) {
  constexpr int64_t kLow = std::numeric_limits<int64_t>::min(), kHigh = std::numeric_limits<int64_t>::max();
  return add(std::move(name), true, [out, min, max](const char* v) {
    return parse_whole(v, min, max, min != kLow, max != kHigh, out);
  });
}

CommandLine& CommandLine::integer(std::string name, int* out, int min, int max) {
  return add(std::move(name), true, [out, min, max](const char* v) {
    int64_t wide = 0;
    auto err = parse_whole(v, min, max, min != std::numeric_limits<int>::min(), max != std::numeric_limits<int>::max(),
                           &wide);
    if (!err) *out = static_cast<int>(wide);   // in [min, max], so it fits
    return err;
  });
}

CommandLine& CommandLine::flag(std::string name, bool* out) {
  return add(std::move(name), false, [out](const char*) -> std::optional<std::string> {
    *out = true;
    return std::nullopt;
  });
}

CommandLine& CommandLine::required(std::string name) {
  required_.push_back(std::move(name));
  return *this;
}

bool CommandLine::given(const std::string& name) const {
  return std::find(given_.begin(), given_.end(), name) != given_.end();
}

CommandLine::Result CommandLine::parse(int argc, const char* const* argv) {
  error_.clear();
  given_.clear();
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "-h" || arg == "--help") return Result::kHelp;
    if (arg == "--version") return Result::kVersion;
    const auto option = std::find_if(options_.begin(), options_.end(), [&](const Option& o) { return o.name == arg; });
    if (option == options_.end()) {
      error_ = "unknown argument '" + arg + "'";
      return Result::kError;
    }
    const char* value = nullptr;
    if (option->takes_value) {
      if (i + 1 >= argc) {
        error_ = arg + " needs a value";
        return Result::kError;
      }
      value = argv[++i];
    }
    if (auto what = option->store(value)) {
      error_ = arg + " " + *what;
      return Result::kError;
    }
    given_.push_back(arg);
  }
  for (const auto& name : required_) {
    if (!given(name)) {
      error_ = name + " is required";
      return Result::kError;
    }
  }
  return Result::kOk;
}

}  // namespace handoff
