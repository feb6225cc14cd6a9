#include "kinmocap/fusion/assignment.h"

#include "kinmocap/util/check.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace kinmocap {
namespace internal {

// Square min-cost perfect assignment, shortest augmenting paths with potentials. a: k x k, row-major.
// Returns col_of_row.
std::vector<int> SolveSquareAssignment(const std::vector<double>& a, int k) {
  const double inf = std::numeric_limits<double>::infinity();
  // 1-based arrays; index 0 is the virtual start column.
  std::vector<double> u(k + 1, 0.0);
  std::vector<double> v(k + 1, 0.0);
  std::vector<int> row_of_col(k + 1, 0);
  std::vector<int> way(k + 1, 0);
  std::vector<double> min_to(k + 1);
  std::vector<char> used(k + 1);
  for (int i = 1; i <= k; ++i) {
    row_of_col[0] = i;
    int j0 = 0;
    std::fill(min_to.begin(), min_to.end(), inf);
    std::fill(used.begin(), used.end(), 0);
    do {
      used[j0] = 1;
      const int i0 = row_of_col[j0];
      double delta = inf;
      int j1 = 0;
      for (int j = 1; j <= k; ++j) {
        if (used[j]) continue;
        const double reduced = a[(i0 - 1) * k + (j - 1)] - u[i0] - v[j];
        if (reduced < min_to[j]) {
          min_to[j] = reduced;
          way[j] = j0;
        }
        if (min_to[j] < delta) {
          delta = min_to[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= k; ++j) {
        if (used[j]) {
          u[row_of_col[j]] += delta;
          v[j] -= delta;
        } else {
          min_to[j] -= delta;
        }
      }
      j0 = j1;
    } while (row_of_col[j0] != 0);
    do {
      const int j1 = way[j0];
      row_of_col[j0] = row_of_col[j1];
      j0 = j1;
    } while (j0 != 0);
  }
  std::vector<int> col_of_row(k, -1);
  for (int j = 1; j <= k; ++j) col_of_row[row_of_col[j] - 1] = j - 1;
  return col_of_row;
}

}  // namespace internal

Assignment SolveAssignment(const Eigen::MatrixXd& cost, double gate) {
  THROW_CHECK(!std::isnan(gate), "assignment gate must not be NaN");
  THROW_CHECK_GE(gate, 0.0, "assignment gate must be >= 0");
  const int rows = static_cast<int>(cost.rows());
  const int cols = static_cast<int>(cost.cols());
  Assignment out;
  out.col_of_row.assign(rows, -1);
  out.row_of_col.assign(cols, -1);
  if (rows == 0 || cols == 0) return out;

  auto allowed = [&](int i, int j) {
    const double c = cost(i, j);
    return std::isfinite(c) && c <= gate;
  };
  double max_allowed = 0.0;
  bool any_allowed = false;
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      if (!allowed(i, j)) continue;
      THROW_CHECK_GE(cost(i, j), 0.0, "allowed assignment costs must be >= 0");
      max_allowed = std::max(max_allowed, cost(i, j));
      any_allowed = true;
    }
  }
  if (!any_allowed) return out;

  // A forbidden pair costs more than any set of allowed pairs: fewer forbidden pairs always win.
  const int k = std::max(rows, cols);
  const double forbidden = (max_allowed + 1.0) * (std::min(rows, cols) + 1);
  std::vector<double> a(static_cast<std::size_t>(k) * k, 0.0);  // dummies cost 0
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) a[i * k + j] = allowed(i, j) ? cost(i, j) : forbidden;
  }
  const std::vector<int> col_of_row = internal::SolveSquareAssignment(a, k);
  for (int i = 0; i < rows; ++i) {
    const int j = col_of_row[i];
    if (j < 0 || j >= cols || !allowed(i, j)) continue;
    out.col_of_row[i] = j;
    out.row_of_col[j] = i;
    out.total_cost += cost(i, j);
    ++out.num_assigned;
  }
  return out;
}

}  // namespace kinmocap
