#include "first_touch.h"

#include <cstdint>

namespace basrelief::detail {

void touch_pages(void* data, std::size_t bytes) {
  constexpr std::size_t kPage = 4096;
  constexpr std::size_t kParallelFrom = std::size_t{8} << 20;  // a thread's start costs more below
  auto* at = static_cast<volatile std::uint8_t*>(data);
  const auto pages = static_cast<std::ptrdiff_t>((bytes + kPage - 1) / kPage);
#pragma omp parallel for schedule(static) if (bytes >= kParallelFrom)
  for (std::ptrdiff_t page = 0; page < pages; ++page)
    at[static_cast<std::size_t>(page) * kPage] = 0;
}

}  // namespace basrelief::detail
