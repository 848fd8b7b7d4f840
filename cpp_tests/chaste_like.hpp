// chaste_like.hpp: a minimal stand-in for the parts of Chaste's cell-based framework that a force class
// touches, with Chaste's names and call shapes (Node, CellPtr with a CellId, NodeBasedCellPopulation,
// AbstractForce::AddForceContribution, the forward Euler numerical method, OffLatticeSimulation).
//
// It is not Chaste: just enough of its structure that cpp_tests/test_chaste_driver.cpp reads like a Chaste
// user project, so that porting the EpitheliumForce class in that file into a real Chaste project means
// replacing this header by Chaste's own. What the stand-in keeps from Chaste:
//   - the population owns the nodes and the cells; a ghost node is a node without a cell;
//   - location indices are positions in the population's arrays and change when cells die; CellIds never
//     change and are never reused, so they are the stable ids epi_field needs for cells. Ghost nodes have
//     no cell: here every node carries a global index (Node::GetIndex) that is never reused. (Chaste
//     recycles the indices of deleted nodes; a port should give ghosts ids that it never recycles, which
//     is easy where ghosts, as here, are never deleted);
//   - a step: clear the applied forces, every force's AddForceContribution adds to them, then forward
//     Euler, r += dt F / damping, and the mesh puts the node back into the periodic box.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <vector>

namespace chaste_like {

using c_vector = std::array<double, 3>;

/// What kind of cell a cell is (in Chaste, a cell property or mutation state).
enum class CellType { Stromal, Epithelial };

class Cell {
 public:
  Cell(uint64_t id, CellType type) : id_(id), type_(type) {}
  uint64_t GetCellId() const { return id_; }
  CellType GetCellType() const { return type_; }

 private:
  uint64_t id_;
  CellType type_;
};
using CellPtr = std::shared_ptr<Cell>;

class Node {
 public:
  Node(unsigned index, const c_vector& location) : index_(index), location_(location) {}
  /// The node's global index, never reused.
  unsigned GetIndex() const { return index_; }
  const c_vector& rGetLocation() const { return location_; }
  c_vector& rGetModifiableLocation() { return location_; }
  const c_vector& rGetAppliedForce() const { return force_; }
  void ClearAppliedForce() { force_ = {0.0, 0.0, 0.0}; }
  void AddAppliedForceContribution(const c_vector& f) {
    for (int d = 0; d < 3; ++d) force_[d] += f[d];
  }

 private:
  unsigned index_;
  c_vector location_;
  c_vector force_{0.0, 0.0, 0.0};
};

/// Nodes in a box periodic in x and y; node i carries cell cells[i], or none (a ghost node).
class NodeBasedCellPopulation {
 public:
  NodeBasedCellPopulation(double width, double depth, double damping)
      : width_(width), depth_(depth), damping_(damping) {}

  unsigned GetNumNodes() const { return static_cast<unsigned>(nodes_.size()); }
  Node* GetNode(unsigned index) { return &nodes_.at(index); }
  /// The cell at a location index, or nullptr for a ghost node.
  CellPtr GetCellUsingLocationIndex(unsigned index) const { return cells_.at(index); }
  bool IsGhostNode(unsigned index) const { return cells_.at(index) == nullptr; }
  double GetDampingConstant(unsigned) const { return damping_; }
  double GetWidth(unsigned dim) const { return dim == 0 ? width_ : depth_; }

  void AddNode(const c_vector& location, CellPtr cell) {
    nodes_.emplace_back(next_index_++, location);
    cells_.push_back(std::move(cell));
  }
  /// A division: the parent cell keeps its node (moved to `parent_location`), the daughter gets a new one.
  void DivideCell(unsigned parent, const c_vector& parent_location, const c_vector& daughter_location,
                  CellPtr daughter) {
    SetNode(parent, parent_location);
    AddNode(Wrap(daughter_location), std::move(daughter));
  }
  /// A death: the node goes, and every later location index moves down by one.
  void RemoveNode(unsigned index) {
    nodes_.erase(nodes_.begin() + index);
    cells_.erase(cells_.begin() + index);
  }
  /// Moves a node, putting it back into the periodic box (Chaste's periodic meshes do this).
  void SetNode(unsigned index, const c_vector& location) { nodes_.at(index).rGetModifiableLocation() = Wrap(location); }

  /// Into [0, width) x [0, depth): x - floor(x / L) L, folded back to 0 if rounding lands on L.
  c_vector Wrap(c_vector r) const {
    r[0] = Wrap1(r[0], width_);
    r[1] = Wrap1(r[1], depth_);
    return r;
  }

 private:
  static double Wrap1(double x, double l) {
    if (x >= 0.0 && x < l) return x;
    double w = x - std::floor(x / l) * l;
    if (w >= l) w -= l;
    if (w < 0.0) w = 0.0;
    return w;
  }
  double width_, depth_, damping_;
  unsigned next_index_ = 0;
  std::vector<Node> nodes_;
  std::vector<CellPtr> cells_;
};

template <unsigned ELEMENT_DIM, unsigned SPACE_DIM = ELEMENT_DIM>
class AbstractForce {
 public:
  virtual ~AbstractForce() = default;
  virtual void AddForceContribution(NodeBasedCellPopulation& rCellPopulation) = 0;
};

/// Chaste's ForwardEulerNumericalMethod: r <- r + dt F / damping, then the population's SetNode.
class ForwardEulerNumericalMethod {
 public:
  void UpdateAllNodePositions(NodeBasedCellPopulation& pop, double dt) const {
    for (unsigned i = 0; i < pop.GetNumNodes(); ++i) {
      Node* node = pop.GetNode(i);
      const c_vector& r = node->rGetLocation();
      const c_vector& f = node->rGetAppliedForce();
      double damping = pop.GetDampingConstant(i);
      c_vector next;
      for (int d = 0; d < 3; ++d) next[d] = r[d] + dt * f[d] / damping;
      pop.SetNode(i, next);
    }
  }
};

/// Chaste's OffLatticeSimulation, reduced to the force loop and the numerical method.
class OffLatticeSimulation {
 public:
  explicit OffLatticeSimulation(NodeBasedCellPopulation& pop) : pop_(pop) {}
  void AddForce(std::shared_ptr<AbstractForce<3>> force) { forces_.push_back(std::move(force)); }
  void SetDt(double dt) { dt_ = dt; }
  /// Runs `steps` steps of dt.
  void Solve(unsigned steps) {
    for (unsigned s = 0; s < steps; ++s) {
      for (unsigned i = 0; i < pop_.GetNumNodes(); ++i) pop_.GetNode(i)->ClearAppliedForce();
      for (auto& f : forces_) f->AddForceContribution(pop_);
      method_.UpdateAllNodePositions(pop_, dt_);
    }
  }

 private:
  NodeBasedCellPopulation& pop_;
  std::vector<std::shared_ptr<AbstractForce<3>>> forces_;
  ForwardEulerNumericalMethod method_;
  double dt_ = 0.001;
};

}  // namespace chaste_like
