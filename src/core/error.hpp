#pragma once
// One exception type for every user-facing failure: its message is a single line that names
// the problem, and the CLI prints it as "cdacn: error: <message>" with a non-zero exit.
#include <stdexcept>
#include <string>

namespace cdacn {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace cdacn
