// File: assignment.h
// -----------------------------------------------------------------------------
// Rectangular minimum-cost assignment with a gate: the Hungarian method
// (Kuhn 1955, "The Hungarian method for the assignment problem", Naval Research
// Logistics Quarterly 2; Munkres 1957), in the O(n^3) shortest-augmenting-path
// form with row/column potentials (Jonker & Volgenant 1987 style).
//
// Problem: rows i (e.g. person tracks) and columns j (e.g. one device's
// bodies), cost(i, j) >= 0. A pair whose cost exceeds `gate` (or is not finite)
// is forbidden and is never assigned. Among all matchings of allowed pairs
// (each row and each column used at most once) the solver returns one with the
// MOST pairs and, among those, the LEAST total cost. Internally the matrix is
// padded to square with zero-cost dummies and forbidden pairs get a cost larger
// than any sum of allowed costs, so the lexicographic objective is exact.
//
// Example:
//   Eigen::MatrixXd cost(2, 3);
//   cost << 10, 500, 40,
//           30, 20, 900;
//   const Assignment a = SolveAssignment(cost, /*gate=*/100.0);
//   // a.col_of_row = {0, 1}: rows 0 -> column 0, 1 -> column 1 (total 30)
#pragma once

#include <Eigen/Core>
#include <vector>

namespace kinmocap {

struct Assignment {
  std::vector<int> col_of_row;  // per row: assigned column, -1 when unassigned
  std::vector<int> row_of_col;  // per column: assigned row, -1 when unassigned
  double total_cost = 0.0;      // sum of the assigned pairs' costs
  int num_assigned = 0;         // number of assigned pairs
};

// Solves the gated assignment described above. cost: rows x columns (either may be 0); allowed
// entries must be >= 0; entries > gate or non-finite are forbidden. gate: >= 0, may be +infinity.
// Throws std::invalid_argument for a negative allowed cost or a negative / NaN gate.
Assignment SolveAssignment(const Eigen::MatrixXd& cost, double gate);

}  // namespace kinmocap
