#pragma once
// The counting allocator of the allocation tests (one per test program: include this header in
// exactly one source file of the program). malloc, calloc, realloc, memalign, aligned_alloc,
// posix_memalign and every operator new are interposed for the whole process (Pinocchio's,
// MuJoCo's and Eigen's allocations included; glibc's __libc_* underneath) and counted while
// dqa::testing::alloc_counting is set. Each test proves the counter works with a canary
// allocation that must be counted.
#include <Eigen/Core>

#include <atomic>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <vector>

extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
void __libc_free(void*);
}

namespace dqa::testing {
inline std::atomic<bool> alloc_counting{false};  ///< count while set
inline std::atomic<long> alloc_count{0};         ///< allocations counted so far
inline void count_allocation() {
  if (alloc_counting.load(std::memory_order_relaxed)) alloc_count.fetch_add(1, std::memory_order_relaxed);
}

/// Counts the allocations made while alive.
struct Counted {
  long start;
  Counted() : start(alloc_count.load()) { alloc_counting = true; }
  ~Counted() { alloc_counting = false; }
  long made() const { return alloc_count.load() - start; }
};

/// The canary: a vector, a malloc and an Eigen::VectorXd inside a counted region must be counted.
/// Returns 0, or 2 (with a message) when the counter does not work.
inline int counter_canary() {
  Counted c;
  std::vector<double> v(16, 1.0);
  void* volatile p = std::malloc(64);
  std::free(p);
  Eigen::VectorXd x = Eigen::VectorXd::Ones(9);
  const long made = c.made();
  std::printf("canary: %ld allocations counted (vector, malloc, Eigen::VectorXd; sum %g)\n", made, v[3] + x.sum());
  if (made < 3) {
    std::printf("FAIL: the allocation counter does not work\n");
    return 2;
  }
  return 0;
}
}  // namespace dqa::testing

extern "C" {
void* malloc(size_t n) {
  dqa::testing::count_allocation();
  return __libc_malloc(n);
}
void* calloc(size_t k, size_t n) {
  dqa::testing::count_allocation();
  return __libc_calloc(k, n);
}
void* realloc(void* p, size_t n) {
  dqa::testing::count_allocation();
  return __libc_realloc(p, n);
}
void free(void* p) { __libc_free(p); }
void* memalign(size_t a, size_t n) {
  dqa::testing::count_allocation();
  return __libc_memalign(a, n);
}
void* aligned_alloc(size_t a, size_t n) {
  dqa::testing::count_allocation();
  return __libc_memalign(a, n);
}
int posix_memalign(void** p, size_t a, size_t n) {
  dqa::testing::count_allocation();
  *p = __libc_memalign(a, n);
  return *p ? 0 : 12;  // ENOMEM
}
}

void* operator new(std::size_t size) {
  dqa::testing::count_allocation();
  if (void* p = __libc_malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  dqa::testing::count_allocation();
  return __libc_malloc(size ? size : 1);
}
void* operator new[](std::size_t size, const std::nothrow_t& t) noexcept { return operator new(size, t); }
void* operator new(std::size_t size, std::align_val_t a) {
  dqa::testing::count_allocation();
  if (void* p = __libc_memalign(static_cast<size_t>(a), size ? size : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size, std::align_val_t a) { return operator new(size, a); }
void operator delete(void* p) noexcept { __libc_free(p); }
void operator delete[](void* p) noexcept { __libc_free(p); }
void operator delete(void* p, std::size_t) noexcept { __libc_free(p); }
void operator delete[](void* p, std::size_t) noexcept { __libc_free(p); }
void operator delete(void* p, std::align_val_t) noexcept { __libc_free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { __libc_free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { __libc_free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { __libc_free(p); }
