#include "stride/core/statistics.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace stride {

double Auroc(std::vector<std::pair<double, bool>> s) {
  std::sort(s.begin(), s.end());
  double pos = 0, neg = 0, rank_sum = 0;
  for (std::size_t k = 0; k < s.size();) {
    std::size_t e = k;
    while (e < s.size() && s[e].first == s[k].first) ++e;
    const double rank = (k + 1 + e) / 2.0;  // average 1-based rank of the tie group
    for (std::size_t m = k; m < e; ++m)
      if (s[m].second)
        rank_sum += rank, ++pos;
      else
        ++neg;
    k = e;
  }
  if (pos == 0 || neg == 0) return std::numeric_limits<double>::quiet_NaN();
  return (rank_sum - pos * (pos + 1) / 2) / (pos * neg);
}

std::array<double, 2> WilsonInterval(int k, int n) {
  if (n <= 0) return {0.0, 1.0};
  constexpr double z = 1.959963984540054;  // two-sided 95%
  const double p = static_cast<double>(k) / n, z2n = z * z / n;
  const double centre = (p + z2n / 2) / (1 + z2n);
  const double half = z * std::sqrt(p * (1 - p) / n + z2n / (4.0 * n)) / (1 + z2n);
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

}  // namespace stride
