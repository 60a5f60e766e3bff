#include <memory>

#include "bindings.hpp"
#include "tabgrasp/kdtree.hpp"

namespace tabgrasp::bindings {

namespace {

template <typename T>
py::array_t<T> toArray(const std::vector<T>& values) {
  return py::array_t<T>(static_cast<py::ssize_t>(values.size()), values.data());
}

// Owns a reference to the numpy buffer so the tree's view of it stays valid.
class PyKDTree {
 public:
  using Buffer = py::array_t<double, py::array::c_style | py::array::forcecast>;

  PyKDTree(Buffer points, int leaf_size) : points_(std::move(points)) {
    if (points_.ndim() != 2 || points_.shape(1) != 3) {
      throw std::invalid_argument("points must have shape (N, 3)");
    }
    tree_ = std::make_unique<KDTree<double>>(points_.data(), points_.shape(0), leaf_size);
  }

  Eigen::Index size() const { return tree_->size(); }
  Buffer points() const { return points_; }

  py::tuple radius(const PointsIn& queries, double radius) const {
    NeighborLists<double> lists;
    {
      py::gil_scoped_release release;
      lists = tree_->radiusBatch(queries, radius);
    }
    return py::make_tuple(toArray(lists.offsets), toArray(lists.indices),
                          toArray(lists.squared_distances));
  }

  py::tuple knn(const PointsIn& queries, int k) const {
    RowMatrix<std::int64_t> indices;
    RowMatrix<double> squared;
    {
      py::gil_scoped_release release;
      tree_->knn(queries, k, &indices, &squared);
    }
    return py::make_tuple(indices, squared);
  }

 private:
  Buffer points_;
  std::unique_ptr<KDTree<double>> tree_;
};

}  // namespace

void bind_kdtree(py::module_& module) {
  py::class_<PyKDTree>(module, "KDTree", "k-d tree over (N, 3) points (nanoflann, no copy).")
      .def(py::init<PyKDTree::Buffer, int>(), py::arg("points"), py::arg("leaf_size") = 10)
      .def_property_readonly("size", &PyKDTree::size)
      .def_property_readonly("points", &PyKDTree::points)
      .def("radius", &PyKDTree::radius, py::arg("queries"), py::arg("radius"),
           "CSR neighbour lists: (offsets (Q+1,), indices (M,), squared distances (M,)).")
      .def("knn", &PyKDTree::knn, py::arg("queries"), py::arg("k"),
           "k nearest: (indices (Q, k) int64, squared distances (Q, k)).");
}

}  // namespace tabgrasp::bindings
