#pragma once
/// Errors that reach the user. `InputError` is bad input (file, key, value): exit code 2.
#include <stdexcept>
#include <string>

namespace scanbench {

/// Bad user input: a malformed or missing file, an unknown key, an out-of-range value.
/// The message is one line naming what and where, and what was expected.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace scanbench
