// Moving bodies' data: the compiled body (in the Model) and its state (in the State). What the
// stages do with them is in bodies.h.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "server/engine/types.h"

namespace sph {

// Orientation in Dim dimensions: an angle about z in 2D, a unit quaternion in 3D; the other is
// unused (angle 0, identity).
struct BodyOrientation {
  Real angle = 0;                                                   // 2D, rad
  Eigen::Quaternion<Real> q = Eigen::Quaternion<Real>::Identity();  // 3D
};

template <int Dim>
Eigen::Matrix<Real, Dim, Dim> rotation_matrix(const BodyOrientation& o) {
  if constexpr (Dim == 2) {
    const Real c = std::cos(o.angle), s = std::sin(o.angle);
    Eigen::Matrix<Real, 2, 2> r;
    r << c, -s, s, c;
    return r;
  } else {
    return o.q.toRotationMatrix();
  }
}

// omega x r: in 2D omega is the z component (omega.z()).
template <int Dim>
Vec<Dim> cross_omega(const Eigen::Matrix<Real, 3, 1>& omega, const Vec<Dim>& r) {
  if constexpr (Dim == 2) {
    return Vec<2>(-omega.z() * r[1], omega.z() * r[0]);
  } else {
    return omega.cross(r);
  }
}

enum class BodyShapeKind { kBox, kSphere };

// One body, compiled: its shape, mass and inertia, its given motion (kinematic) and where its
// surface particles lie in the model's body particle arrays.
template <int Dim>
struct CompiledBody {
  std::string label;  // "bodies[2] (duck)" for messages
  bool dynamic = false;
  BodyShapeKind shape = BodyShapeKind::kBox;
  Vec<Dim> half = Vec<Dim>::Zero();  // kBox: half the edge lengths, m
  Real radius = 0;                   // kSphere: m
  Real bound = 0;                    // the largest distance of a surface point from the centre, m
  // Dynamic: mass (kg; kg/m in 2D) and the inertia about the centre in the body frame (diagonal;
  // in 2D only zz), kg m^2.
  Real mass = 0;
  Eigen::Matrix<Real, 3, 1> inertia = Eigen::Matrix<Real, 3, 1>::Zero();
  // The pose and velocities at t = 0; kinematic: centre(t) = center0 + velocity t + amplitude
  // sin(2 pi frequency t + phase), orientation(t) = the rotation by omega t after orientation0.
  Vec<Dim> center0 = Vec<Dim>::Zero();
  BodyOrientation orientation0;
  Vec<Dim> velocity = Vec<Dim>::Zero();
  Eigen::Matrix<Real, 3, 1> omega = Eigen::Matrix<Real, 3, 1>::Zero();
  Vec<Dim> amplitude = Vec<Dim>::Zero();
  Real angular_frequency = 0, phase = 0;  // 2 pi frequency (rad/s), rad
  // Its surface particles: [first, first + count) of BodyParticles, sorted by cell of a grid of
  // cell size h in the body frame (cells_lo its corner, cell_counts cells along each axis;
  // cell_start[c] .. cell_start[c + 1] the particles of linear cell c, relative to first).
  uint32_t first = 0, count = 0;
  Vec<Dim> cells_lo = Vec<Dim>::Zero();
  IVec<Dim> cell_counts = IVec<Dim>::Zero();
  std::vector<uint32_t> cell_start;
};

// Every body's surface particles, in body order, in each body's own frame.
template <int Dim>
struct BodyParticles {
  VecArray<Dim> local;         // positions relative to the centre, body frame, m
  RealArray psi;               // weights in the density sum, kg (as the static solids')
  std::vector<uint32_t> body;  // the body each belongs to
  size_t size() const { return local.size(); }
};

// One body's state proper: pose and velocities, and what the fluid did to it in the last step.
template <int Dim>
struct BodyState {
  Vec<Dim> center = Vec<Dim>::Zero();  // m
  BodyOrientation orientation;
  Vec<Dim> velocity = Vec<Dim>::Zero();                                 // m/s
  Eigen::Matrix<Real, 3, 1> omega = Eigen::Matrix<Real, 3, 1>::Zero();  // rad/s (2D: z)
  // The fluid's force (N; N/m in 2D) and torque about the centre (N m; z in 2D) on it over the
  // last step (derived: the next step's force stage makes them again).
  Vec<Dim> force = Vec<Dim>::Zero();
  Eigen::Matrix<Real, 3, 1> torque = Eigen::Matrix<Real, 3, 1>::Zero();
};

}  // namespace sph
