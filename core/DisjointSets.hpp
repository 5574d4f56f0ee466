#pragma once
/// Union-find over 0..n-1 with path halving; a set's root is its smallest member, so the
/// sets and their roots do not depend on the order the unions came in.
#include <algorithm>
#include <numeric>
#include <vector>

namespace scanbench {

struct DisjointSets {
  std::vector<int> parent;
  explicit DisjointSets(int n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  int find(int i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  }
  void unite(int a, int b) {
    a = find(a), b = find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
};

}  // namespace scanbench
