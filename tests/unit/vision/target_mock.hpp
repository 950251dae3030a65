// Forcing one Highway SIMD target in a test (the dispatcher otherwise only runs the best one the
// machine has), restored when the scope ends, even on failure.
#pragma once

#include <cstdint>

#include <hwy/targets.h>

namespace monoalt::test::vision {

struct TargetMock {
  explicit TargetMock(std::int64_t target) { hwy::SetSupportedTargetsForTest(target); }
  ~TargetMock() { hwy::SetSupportedTargetsForTest(0); }
  TargetMock(const TargetMock&) = delete;
  TargetMock& operator=(const TargetMock&) = delete;
};

}  // namespace monoalt::test::vision
