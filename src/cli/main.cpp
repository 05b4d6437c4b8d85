// cdacn command-line tool: placeholder main until the CLI lands.
#include <iostream>

int main() {
  std::cerr << "cdacn: no commands yet\n";
  return 2;
}
