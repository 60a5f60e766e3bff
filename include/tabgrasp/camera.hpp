// Pinhole camera in the OpenCV convention: x right, y down, z forward; pixel (u, v) =
// (column, row) with the origin at the centre of the top-left pixel.
#pragma once

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <limits>

#include "tabgrasp/types.hpp"

namespace tabgrasp {

template <typename Scalar>
class PinholeCamera {
 public:
  using Mat3 = Matrix3<Scalar>;
  using Mat4 = Matrix4<Scalar>;
  using Vec3 = Vector3<Scalar>;
  using Projection = Eigen::Matrix<Scalar, 3, 4>;

  /// K: 3x3 intrinsics; T_world_camera: pose of the camera in the world (maps camera
  /// coordinates to world coordinates); width, height: image size in pixels.
  PinholeCamera(const Mat3& K, const Mat4& T_world_camera, int width, int height)
      : K_(K), T_world_camera_(T_world_camera), width_(width), height_(height) {
    validate();
    R_camera_world_ = T_world_camera_.template topLeftCorner<3, 3>().transpose();
    t_camera_world_ = -R_camera_world_ * T_world_camera_.template topRightCorner<3, 1>();
    K_inverse_ = K_.inverse();
  }

  /// OpenCV extrinsics: x_camera = R * x_world + t.
  static PinholeCamera fromOpenCV(const Mat3& K, const Mat3& R, const Vec3& t, int width,
                                  int height) {
    detail::requireFinite(R, "R");
    detail::requireFinite(t, "t");
    Mat4 T = Mat4::Identity();
    T.template topLeftCorner<3, 3>() = R.transpose();
    T.template topRightCorner<3, 1>() = -R.transpose() * t;
    return PinholeCamera(K, T, width, height);
  }

  const Mat3& K() const { return K_; }
  const Mat3& K_inverse() const { return K_inverse_; }
  const Mat4& T_world_camera() const { return T_world_camera_; }
  int width() const { return width_; }
  int height() const { return height_; }
  const Mat3& R_camera_world() const { return R_camera_world_; }
  const Vec3& t_camera_world() const { return t_camera_world_; }
  Vec3 center() const { return T_world_camera_.template topRightCorner<3, 1>(); }

  /// P = K [R | t], mapping homogeneous world points to homogeneous pixels.
  Projection projectionMatrix() const {
    Projection P;
    P.template leftCols<3>() = K_ * R_camera_world_;
    P.col(3) = K_ * t_camera_world_;
    return P;
  }

  Vec3 toCamera(const Vec3& world) const { return R_camera_world_ * world + t_camera_world_; }

  /// Pixel of one world point; NaN when it is at or behind the camera plane.
  Eigen::Matrix<Scalar, 2, 1> projectPoint(const Vec3& world) const {
    const Vec3 camera = toCamera(world);
    if (!(camera.z() > Scalar(0))) {
      return Eigen::Matrix<Scalar, 2, 1>::Constant(std::numeric_limits<Scalar>::quiet_NaN());
    }
    const Vec3 image = K_ * camera;
    return image.template head<2>() / image.z();
  }

  /// Pixels of world points; points at or behind the camera plane give NaN pixels, since
  /// no pixel sees them.
  template <typename Derived>
  Points2<Scalar> project(const Eigen::MatrixBase<Derived>& points) const {
    detail::require(points.cols() == 3, "points must have 3 columns");
    Points2<Scalar> pixels(points.rows(), 2);
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
      pixels.row(i) = projectPoint(points.row(i).transpose()).transpose();
    }
    return pixels;
  }

  /// Depth (camera z) of each world point.
  template <typename Derived>
  Eigen::Matrix<Scalar, Eigen::Dynamic, 1> depth(const Eigen::MatrixBase<Derived>& points) const {
    detail::require(points.cols() == 3, "points must have 3 columns");
    Eigen::Matrix<Scalar, Eigen::Dynamic, 1> z(points.rows());
    for (Eigen::Index i = 0; i < points.rows(); ++i) z(i) = toCamera(points.row(i).transpose()).z();
    return z;
  }

  /// True where a point is in front of the camera and projects inside the image.
  template <typename Derived>
  Eigen::Array<bool, Eigen::Dynamic, 1> visible(const Eigen::MatrixBase<Derived>& points) const {
    const Points2<Scalar> pixels = project(points);
    Eigen::Array<bool, Eigen::Dynamic, 1> inside(points.rows());
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
      inside(i) = insideImage(pixels(i, 0), pixels(i, 1));
    }
    return inside;
  }

  /// Pixel area covers [-0.5, width - 0.5) x [-0.5, height - 0.5); NaN is outside.
  bool insideImage(Scalar u, Scalar v) const {
    return u >= Scalar(-0.5) && u < Scalar(width_) - Scalar(0.5) && v >= Scalar(-0.5) &&
           v < Scalar(height_) - Scalar(0.5);
  }

  /// World-frame unit ray direction through each pixel; every ray starts at center().
  template <typename Derived>
  Points3<Scalar> rayDirections(const Eigen::MatrixBase<Derived>& pixels) const {
    detail::require(pixels.cols() == 2, "pixels must have 2 columns");
    const Mat3 R_world_camera = R_camera_world_.transpose();
    Points3<Scalar> directions(pixels.rows(), 3);
    for (Eigen::Index i = 0; i < pixels.rows(); ++i) {
      const Vec3 camera = K_inverse_ * Vec3(pixels(i, 0), pixels(i, 1), Scalar(1));
      directions.row(i) = (R_world_camera * camera).normalized().transpose();
    }
    return directions;
  }

 private:
  void validate() const {
    detail::requireFinite(K_, "K");
    detail::requireFinite(T_world_camera_, "T_world_camera");
    detail::require(width_ > 0 && height_ > 0, "image width and height must be positive");
    detail::require(K_(0, 0) > Scalar(0) && K_(1, 1) > Scalar(0),
                    "K must have positive focal lengths fx, fy");
    detail::require(K_(1, 0) == Scalar(0) && K_(2, 0) == Scalar(0) && K_(2, 1) == Scalar(0) &&
                        K_(2, 2) == Scalar(1),
                    "K must be upper triangular with K[2,2] == 1");
    const Mat3 R = T_world_camera_.template topLeftCorner<3, 3>();
    const Scalar tolerance = Scalar(1e-6);
    detail::require((R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff() < tolerance &&
                        std::abs(R.determinant() - Scalar(1)) < tolerance,
                    "T_world_camera rotation must be orthonormal with determinant +1");
    const Eigen::Matrix<Scalar, 1, 4> last_row(0, 0, 0, 1);
    detail::require(T_world_camera_.row(3) == last_row,
                    "T_world_camera last row must be [0, 0, 0, 1]");
  }

  Mat3 K_;
  Mat4 T_world_camera_;
  int width_;
  int height_;
  Mat3 R_camera_world_;
  Vec3 t_camera_world_;
  Mat3 K_inverse_;
};

}  // namespace tabgrasp
