// The command-line parser of the runtime's executables (handoff-runtime,
// handoff-sim-bridge, handoff-bench). Each option is declared with its destination and
// range, so a bad value is one clear error line instead of a silent default or an
// uncaught std::stoi exception.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace handoff {

class CommandLine {
 public:
  enum class Result { kOk, kHelp, kVersion, kError };

  CommandLine& text(std::string name, std::string* out);
  CommandLine& text(std::string name, std::optional<std::string>* out);
  CommandLine& choice(std::string name, std::string* out, std::vector<std::string> allowed);
  // Finite numbers in [min, max].
  CommandLine& number(std::string name, double* out, double min = -std::numeric_limits<double>::infinity(),
                      double max = std::numeric_limits<double>::infinity());
  // Whole numbers in [min, max] (no fraction, no trailing text).
  CommandLine& integer(std::string name, int64_t* out, int64_t min = std::numeric_limits<int64_t>::min(),
                       int64_t max = std::numeric_limits<int64_t>::max());
  CommandLine& integer(std::string name, int* out, int min = std::numeric_limits<int>::min(),
                       int max = std::numeric_limits<int>::max());
  CommandLine& flag(std::string name, bool* out);
  // An option that must be given (checked after parsing).
  CommandLine& required(std::string name);

  // -h/--help gives kHelp, --version kVersion (print_version in common/version.hpp); on
  // kError, error() says what was wrong (without a program prefix).
  Result parse(int argc, const char* const* argv);
  const std::string& error() const { return error_; }
  bool given(const std::string& name) const;

 private:
  struct Option {
    std::string name;
    bool takes_value = true;
    // Stores the value, or returns what is wrong with it.
    std::function<std::optional<std::string>(const char*)> store;
  };
  CommandLine& add(std::string name, bool takes_value, std::function<std::optional<std::string>(const char*)> store);

  std::vector<Option> options_;
  std::vector<std::string> required_, given_;
  std::string error_;
};

}  // namespace handoff
