#pragma once

// Small statistics the reports share (`stride evaluate`, `stride bench navigate`).

#include <array>
#include <utility>
#include <vector>

namespace stride {

/// Area under the ROC curve of score (first) for the positives (second): the
/// chance that a random positive scores above a random negative, ties
/// counted half. NaN without both positives and negatives.
double Auroc(std::vector<std::pair<double, bool>> scored);

/// The 95% Wilson score interval of `k` successes in `n` trials, within [0, 1];
/// [0, 1] for n = 0. @pre 0 <= k <= n.
std::array<double, 2> WilsonInterval(int k, int n);

}  // namespace stride
