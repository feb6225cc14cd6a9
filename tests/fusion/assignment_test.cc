#include "kinmocap/fusion/assignment.h"

#include <cmath>
#include <gtest/gtest.h>
#include <limits>
#include <random>

namespace kinmocap {
namespace {

struct BruteForceBest {
  int num_assigned = 0;
  double total_cost = 0.0;
};

// Every partial matching of allowed pairs; best = most pairs, then least cost.
void Enumerate(const Eigen::MatrixXd& cost,
               double gate,
               int row,
               std::vector<char>& col_used,
               int count,
               double sum,
               BruteForceBest& best) {
  if (row == cost.rows()) {
    if (count > best.num_assigned || (count == best.num_assigned && sum < best.total_cost)) {
      best.num_assigned = count;
      best.total_cost = sum;
    }
    return;
  }
  Enumerate(cost, gate, row + 1, col_used, count, sum, best);  // row unassigned
  for (int j = 0; j < cost.cols(); ++j) {
    if (col_used[j] || !(cost(row, j) <= gate)) continue;
    col_used[j] = 1;
    Enumerate(cost, gate, row + 1, col_used, count + 1, sum + cost(row, j), best);
    col_used[j] = 0;
  }
}

BruteForceBest BruteForce(const Eigen::MatrixXd& cost, double gate) {
  BruteForceBest best;
  std::vector<char> col_used(cost.cols(), 0);
  Enumerate(cost, gate, 0, col_used, 0, 0.0, best);
  return best;
}

// The returned assignment is a valid matching of allowed pairs whose totals match its own fields.
void ExpectConsistent(const Eigen::MatrixXd& cost, double gate, const Assignment& a) {
  ASSERT_EQ(a.col_of_row.size(), static_cast<std::size_t>(cost.rows()));
  ASSERT_EQ(a.row_of_col.size(), static_cast<std::size_t>(cost.cols()));
  double sum = 0.0;
  int count = 0;
  for (int i = 0; i < cost.rows(); ++i) {
    const int j = a.col_of_row[i];
    if (j < 0) continue;
    ASSERT_LT(j, cost.cols());
    EXPECT_EQ(a.row_of_col[j], i);
    EXPECT_LE(cost(i, j), gate) << "a gated pair was assigned";
    sum += cost(i, j);
    ++count;
  }
  for (int j = 0; j < cost.cols(); ++j) {
    if (a.row_of_col[j] >= 0) {
      EXPECT_EQ(a.col_of_row[a.row_of_col[j]], j);
    }
  }
  EXPECT_EQ(count, a.num_assigned);
  EXPECT_NEAR(sum, a.total_cost, 1e-9);
}

TEST(SolveAssignment, Nominal) {
  Eigen::MatrixXd cost(3, 3);
  cost << 4, 1, 3,  //
      2, 0, 5,      //
      3, 2, 2;
  const Assignment a = SolveAssignment(cost, std::numeric_limits<double>::infinity());
  EXPECT_EQ(a.col_of_row, (std::vector<int>{1, 0, 2}));
  EXPECT_DOUBLE_EQ(a.total_cost, 5.0);
  EXPECT_EQ(a.num_assigned, 3);
}

TEST(SolveAssignment, HeaderExample) {
  Eigen::MatrixXd cost(2, 3);
  cost << 10, 500, 40,  //
      30, 20, 900;
  const Assignment a = SolveAssignment(cost, 100.0);
  EXPECT_EQ(a.col_of_row, (std::vector<int>{0, 1}));
  EXPECT_EQ(a.row_of_col, (std::vector<int>{0, 1, -1}));
  EXPECT_DOUBLE_EQ(a.total_cost, 30.0);
}

TEST(SolveAssignment, GatedPairsAreNeverAssignedEvenIfThatLeavesRowsOpen) {
  Eigen::MatrixXd cost(2, 2);
  cost << 10, 150,  //
      120, 900;
  // Ungated the optimum is {0->1, 1->0} (270); with gate 100 only (0, 0) is allowed.
  const Assignment a = SolveAssignment(cost, 100.0);
  EXPECT_EQ(a.col_of_row, (std::vector<int>{0, -1}));
  EXPECT_EQ(a.num_assigned, 1);
}

TEST(SolveAssignment, AllGatedAndEmpty) {
  Eigen::MatrixXd cost = Eigen::MatrixXd::Constant(3, 2, 1000.0);
  cost(1, 1) = std::numeric_limits<double>::quiet_NaN();
  const Assignment a = SolveAssignment(cost, 999.0);
  EXPECT_EQ(a.num_assigned, 0);
  EXPECT_EQ(a.col_of_row, (std::vector<int>{-1, -1, -1}));
  EXPECT_EQ(a.row_of_col, (std::vector<int>{-1, -1}));

  const Assignment none = SolveAssignment(Eigen::MatrixXd(0, 4), 1.0);
  EXPECT_EQ(none.row_of_col, (std::vector<int>{-1, -1, -1, -1}));
  EXPECT_TRUE(none.col_of_row.empty());
}

TEST(SolveAssignment, RejectsInvalidInput) {
  Eigen::MatrixXd cost(1, 1);
  cost << -1.0;
  EXPECT_THROW(SolveAssignment(cost, 10.0), std::invalid_argument);
  cost << 1.0;
  EXPECT_THROW(SolveAssignment(cost, -1.0), std::invalid_argument);
  EXPECT_THROW(SolveAssignment(cost, std::numeric_limits<double>::quiet_NaN()), std::invalid_argument);
}

TEST(SolveAssignment, MatchesBruteForceOnRandomRectangularMatrices) {
  std::mt19937 rng(12345);
  std::uniform_int_distribution<int> size(0, 6);
  std::uniform_real_distribution<double> value(0.0, 100.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int trial = 0; trial < 600; ++trial) {
    const int rows = size(rng);
    const int cols = size(rng);
    Eigen::MatrixXd cost(rows, cols);
    // Integer-valued costs in some trials so that ties occur.
    const bool integer = trial % 3 == 0;
    for (int i = 0; i < rows; ++i) {
      for (int j = 0; j < cols; ++j) cost(i, j) = integer ? std::floor(value(rng) / 20.0) : value(rng);
    }
    const double gate = unit(rng) < 0.2 ? std::numeric_limits<double>::infinity() : value(rng) * 1.2;
    SCOPED_TRACE(testing::Message() << "trial " << trial << " " << rows << "x" << cols << " gate " << gate);
    const Assignment a = SolveAssignment(cost, gate);
    ExpectConsistent(cost, gate, a);
    const BruteForceBest best = BruteForce(cost, gate);
    EXPECT_EQ(a.num_assigned, best.num_assigned);
    EXPECT_NEAR(a.total_cost, best.total_cost, 1e-9);
  }
}

}  // namespace
}  // namespace kinmocap
