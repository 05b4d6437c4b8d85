// What the integrity checks cost a checkpoint (docs/benchmarks.md, "Checkpoint integrity"):
//   Sha256File/<MiB>         SHA-256 of a file already in the page cache (what a checkpoint
//                            adds per file after writing it, and what resume reads to verify)
//   AtomicWrite/<MiB>        write_file_atomically: the checked write, fsync, rename and the
//                            directory's fsync (the fsync is what a checkpoint now waits for)
// bytes_per_second is the throughput. Files go to a temporary directory under $TMPDIR (or
// /tmp), removed at the end; put TMPDIR on the disk the runs use to measure that disk.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>

#include "core/atomic_file.hpp"
#include "core/hash.hpp"

namespace {

namespace fs = std::filesystem;

fs::path scratch() {
  std::string tmpl = (fs::temp_directory_path() / "cdacn-bench-XXXXXX").string();
  if (!mkdtemp(tmpl.data())) return {};
  return tmpl;
}

std::string payload(std::size_t mib) {
  std::string bytes(mib << 20, '\0');
  std::uint64_t x = 88172645463325252ULL;  // xorshift: incompressible, no RNG measured
  for (std::size_t i = 0; i + 8 <= bytes.size(); i += 8) {
    x ^= x << 13;
    x ^= x >> 7;
    x ^= x << 17;
    std::memcpy(&bytes[i], &x, 8);
  }
  return bytes;
}

void Sha256File(benchmark::State& state) {
  const fs::path dir = scratch();
  const std::string bytes = payload(static_cast<std::size_t>(state.range(0)));
  cdacn::write_file_atomically(dir / "f", bytes);
  for (auto _ : state) benchmark::DoNotOptimize(cdacn::sha256_file(dir / "f"));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(bytes.size()));
  fs::remove_all(dir);
}
BENCHMARK(Sha256File)->Arg(64)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();

void AtomicWrite(benchmark::State& state) {
  const fs::path dir = scratch();
  const std::string bytes = payload(static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) cdacn::write_file_atomically(dir / "f", bytes);
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(bytes.size()));
  fs::remove_all(dir);
}
BENCHMARK(AtomicWrite)->Arg(64)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
