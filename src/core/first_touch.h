#pragma once
// Large buffers, first touched on every thread. The first write to a fresh page makes the kernel
// zero it (and, on the VMs we measured, the host back it: 1.5 s a GB there on one core, 0.8 on
// two); a buffer that one thread allocates and fills (a decoder's output, a vector's zeroing)
// pays that on one core while the other waits.
#include <cstddef>
#include <memory>
#include <new>
#include <type_traits>
#include <utility>

namespace basrelief::detail {

/// Writes a zero byte to every 4 KiB page of [data, data + bytes), on all threads when the
/// buffer is large (below a few MB, on this thread). For a buffer that will be overwritten whole.
void touch_pages(void* data, std::size_t bytes);

/// std::allocator, except that a value-initialised element (vector(n), resize(n)) is
/// default-initialised: trivial elements are left as they are, so that a parallel loop, not the
/// vector's constructor, makes the first touch of their pages.
template <class T>
struct DefaultInitAllocator : std::allocator<T> {
  template <class U>
  struct rebind {
    using other = DefaultInitAllocator<U>;
  };
  DefaultInitAllocator() = default;
  template <class U>
  DefaultInitAllocator(const DefaultInitAllocator<U>&) noexcept {}
  template <class U>
  void construct(U* at) noexcept(std::is_nothrow_default_constructible_v<U>) {
    ::new (static_cast<void*>(at)) U;
  }
  template <class U, class... Args>
  void construct(U* at, Args&&... args) {
    ::new (static_cast<void*>(at)) U(std::forward<Args>(args)...);
  }
};

}  // namespace basrelief::detail
