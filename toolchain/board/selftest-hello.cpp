// The static aarch64 C++ program of `board.sh selftest` (compiled on the host with
// aarch64-linux-gnu-g++ -static -pthread, run in the guest).
#include <iostream>
#include <thread>
#include <sys/utsname.h>
int main() {
  utsname u{};
  uname(&u);
  int v = 0;
  std::thread t([&v] { v = 42; });
  t.join();
  std::cout << "hello from " << u.machine << " thread=" << v << std::endl;
  return v == 42 ? 0 : 1;
}
