// The fit's three ambient-field models. Each adds a nuisance field to the
// magnet's prediction and eliminates it (variable projection): the optimal
// nuisance is linear in the residuals, so it is solved for in closed form at
// every pass and the 6x6 normal equations of [T_c; rotation] are reduced by
// it. The fit (relpose_fit.cpp) feeds a model each sample's weighted residual
// r_i = y_i - b_i and prediction Jacobian J_i = db_i/dx (3x6) and takes back
// the reduced system; the solver (damped_least_squares.h) sees only that.
//
//   ConstantAmbient     c                     3 unknowns  step 3, sensor still
//   StillSensorAmbient  c + (R_s,i - R_s,0)' e  6         step 3, sensor rolls
//   MovingSensorAmbient R_s,i' e + o            6         step 4, sensor swings
//
// c, o in sensor axes (Earth + anomalies + hard iron; the hard iron), e the
// field in the navigation frame. Interface (all three):
//   begin()                 clear the sums of a pass
//   add(sample, w, r, J)    one sample's residual and Jacobian, weight w
//   reduce(inv_var, sys)    the reduced normal equations; false if singular
//   at(sample, sys)         the eliminated ambient at a sample (robust weights)
//   recentre(sys)           take the next pass's sums about sys's ambient
//   kNuisance               unknowns eliminated; kRecentres: recentre() acts
#pragma once

#include "common/eigen.h"
#include "common/relpose/relpose_fit.h"

namespace magstride {

// What one pass hands the solver: the reduced Gauss-Newton system of the
// cost 1/2 |W^1/2 (r - J dx - A dbeta)|^2 minimised over the nuisance beta,
// with the solver's convention dx = H^-1 g (H = J'WJ reduced, g = J'Wr
// reduced), and the nuisance found.
template <typename T>
struct ReducedSystem {
  Eigen::Matrix<T, 6, 6> H = Eigen::Matrix<T, 6, 6>::Zero();
  Eigen::Matrix<T, 6, 1> g = Eigen::Matrix<T, 6, 1>::Zero();
  T cost = T(0);       // data cost, the nuisance's ridge and the rotation prior
  T data_cost = T(0);  // r'Wr at the optimal nuisance (the rms)
  Vec3<T> ambient_sensor_uT = Vec3<T>::Zero();  // c or o
  Vec3<T> ambient_nav_uT = Vec3<T>::Zero();     // e (turning models)
};

// The sums every model needs: with the nuisance eliminated by centring, the
// reduced system is the weighted covariance of (J, r) about their means.
template <typename T>
struct CentringSums {
  using Jac = Eigen::Matrix<T, 3, 6>;
  Eigen::Matrix<T, 6, 6> JtJ = Eigen::Matrix<T, 6, 6>::Zero();
  Eigen::Matrix<T, 6, 1> Jtr = Eigen::Matrix<T, 6, 1>::Zero();
  Jac Jsum = Jac::Zero();
  Vec3<T> rsum = Vec3<T>::Zero();
  T wsum = T(0), rr = T(0);

  void clear() {
    JtJ.setZero();
    Jtr.setZero();
    Jsum.setZero();
    rsum.setZero();
    wsum = T(0);
    rr = T(0);
  }
  void add(T w, const Vec3<T>& r, const Jac& J) {
    JtJ.noalias() += w * J.transpose().lazyProduct(J);
    Jtr.noalias() += w * J.transpose().lazyProduct(r);
    Jsum += w * J;
    rsum += w * r;
    rr += w * r.squaredNorm();
    wsum += w;
  }
};

// One constant vector c in sensor axes (and variant B's scalar constant, in
// row 0). The optimal c is the weighted mean of r - J dx:
//   H = J'WJ - wsum Jm'Jm,  g = J'Wr - wsum Jm'rm,  cost = r'Wr - wsum |rm|^2,
// Jm, rm the weighted means; c = rm.
template <typename T>
class ConstantAmbient {
 public:
  using Jac = Eigen::Matrix<T, 3, 6>;
  static constexpr int kNuisance = 3;
  static constexpr bool kRecentres = false;

  void begin() { sums_.clear(); }
  void add(const RelPoseSample<T>&, T w, const Vec3<T>& r, const Jac& J) { sums_.add(w, r, J); }
  bool reduce(T inv_var, ReducedSystem<T>& sys) const {
    const CentringSums<T>& s = sums_;
    const Jac Jm = s.Jsum / s.wsum;
    const Vec3<T> rm = s.rsum / s.wsum;
    sys.H = inv_var * (s.JtJ - s.wsum * Jm.transpose().lazyProduct(Jm));
    sys.g = inv_var * (s.Jtr - s.wsum * Jm.transpose().lazyProduct(rm));
    sys.data_cost = inv_var * (s.rr - s.wsum * rm.squaredNorm());
    sys.cost = sys.data_cost;
    sys.ambient_sensor_uT = rm;
    return true;
  }
  Vec3<T> at(const RelPoseSample<T>&, const ReducedSystem<T>& sys) const { return sys.ambient_sensor_uT; }
  void recentre(const ReducedSystem<T>&) {}

 private:
  CentringSums<T> sums_;
};

// The two turning models share one form: ambient_i = D_i' e + o, linear in
// beta = (e; o) with A_i = [D_i' I]; D_i = R_s,i - R_ref. The sums are taken
// about the last pass's beta0 (the ambient is ~50 uT against sub-uT
// residuals: in float the reduced cost would otherwise be lost in the
// cancellation of squares). With M = sum w A'A, K = sum w A'J, a = sum w A'r
// (A'A = [D D'  D; D'  I]), r taken about beta0:
//   H = J'WJ - K' M^-1 K,  g = J'Wr - K' M^-1 a,  beta = beta0 + M^-1 a.
// A swing turns the foot mostly about one axis, along which e and o cannot
// be told apart: a ridge rho = kEarthRidge wsum on e gives that share to o.
// Larger ridges bias the rotation where the axis wanders (on a noise-free
// synthetic swing: 1e-3 17 mrad, 1e-4 1.7, 1e-6 0.2); a swing about one
// fixed axis still solves in float at 1e-6 and 1e-8.
template <typename T>
class LinearAmbient {
 public:
  using Jac = Eigen::Matrix<T, 3, 6>;
  using Mat6 = Eigen::Matrix<T, 6, 6>;
  using Vec6 = Eigen::Matrix<T, 6, 1>;
  static constexpr int kNuisance = 6;
  static constexpr bool kRecentres = true;

  void begin() {
    sums_.clear();
    Rsum_.setZero();
    DDsum_.setZero();
    RJsum_.setZero();
    Rrsum_.setZero();
  }
  void recentre(const ReducedSystem<T>& sys) {
    beta0_.template head<3>() = sys.ambient_nav_uT;
    beta0_.template tail<3>() = sys.ambient_sensor_uT;
  }

 protected:
  static constexpr T kEarthRidge = T(1e-6);

  // r about beta0, then into the sums; with_DD: D D' is not the identity.
  void add_about_beta0(const Mat3<T>& D, T w, Vec3<T> r, const Jac& J, bool with_DD) {
    r -= D.transpose() * beta0_.template head<3>() + beta0_.template tail<3>();
    sums_.add(w, r, J);
    Rsum_ += w * D;
    if (with_DD) DDsum_.noalias() += w * D.lazyProduct(D.transpose());
    RJsum_.noalias() += w * D.lazyProduct(J);
    Rrsum_.noalias() += w * D.lazyProduct(r);
  }
  // M_ee: sum w D D' + rho I, the e block of M.
  bool reduce_with(const Mat3<T>& M_ee, T rho, T inv_var, ReducedSystem<T>& sys) const;

  CentringSums<T> sums_;
  Mat3<T> Rsum_ = Mat3<T>::Zero();   // sum w D
  Mat3<T> DDsum_ = Mat3<T>::Zero();  // sum w D D' (still sensor)
  Jac RJsum_ = Jac::Zero();          // sum w D J
  Vec3<T> Rrsum_ = Vec3<T>::Zero();  // sum w D r
  Vec6 beta0_ = Vec6::Zero();
};

template <typename T>
bool LinearAmbient<T>::reduce_with(const Mat3<T>& M_ee, T rho, T inv_var, ReducedSystem<T>& sys) const {
  const CentringSums<T>& s = sums_;
  Mat6 M;
  M.template block<3, 3>(0, 0) = M_ee;
  M.template block<3, 3>(0, 3) = Rsum_;
  M.template block<3, 3>(3, 0) = Rsum_.transpose();
  M.template block<3, 3>(3, 3) = Mat3<T>::Identity() * s.wsum;
  Mat6 K;
  K.template block<3, 6>(0, 0) = RJsum_;
  K.template block<3, 6>(3, 0) = s.Jsum;
  Vec6 a_s;
  a_s.template head<3>() = Rrsum_;
  a_s.template tail<3>() = s.rsum;
  Vec6 a = a_s;  // the ridge acts on the whole e, not the step
  a.template head<3>() -= rho * beta0_.template head<3>();
  const Eigen::LLT<Mat6> m_llt(M);
  if (m_llt.info() != Eigen::Success) return false;
  Mat6 MiK;  // column by column: no blocked solve (heap fallback)
  for (int j = 0; j < 6; ++j) MiK.col(j) = m_llt.solve(Vec6(K.col(j)));
  const Vec6 dbeta = m_llt.solve(a);
  const Vec6 beta = beta0_ + dbeta;
  sys.H = inv_var * (s.JtJ - K.transpose().lazyProduct(MiK));
  sys.g = inv_var * (s.Jtr - MiK.transpose().lazyProduct(a));
  // Data part at beta: r'Wr - 2 a_s'db + db'M db, with M db = a - rho [de; 0].
  const T de2 = dbeta.template head<3>().squaredNorm();
  sys.data_cost = inv_var * (s.rr - T(2) * a_s.dot(dbeta) + dbeta.dot(a) - rho * de2);
  sys.cost = sys.data_cost + inv_var * rho * beta.template head<3>().squaredNorm();
  sys.ambient_nav_uT = beta.template head<3>();
  sys.ambient_sensor_uT = beta.template tail<3>();
  return true;
}

// Step 3 with the sensor rolling (RelPoseFitConfig::still_sensor_turns): the
// standing foot rolls by ~0.04 rad through a stance and the Earth field turns
// with it. R_s,i' e + o is written c + (R_s,i - R_s,0)' e, c the ambient at
// the first sample used: the same model, but its e block is built from the
// small differences D_i, not as the near-cancellation of wsum I against the
// o block's share, which in float for a sensor that barely turns leaves a
// pivot of a few epsilons (and garbage fits with rms 0).
template <typename T>
class StillSensorAmbient : public LinearAmbient<T> {
 public:
  using typename LinearAmbient<T>::Jac;
  explicit StillSensorAmbient(const Mat3<T>& C_nav_from_sensor_first) : R_first_(C_nav_from_sensor_first) {}

  void add(const RelPoseSample<T>& s, T w, const Vec3<T>& r, const Jac& J) {
    this->add_about_beta0(s.C_nav_from_sensor - R_first_, w, r, J, true);
  }
  bool reduce(T inv_var, ReducedSystem<T>& sys) const {
    const T rho = this->kEarthRidge * this->sums_.wsum;
    return this->reduce_with(Mat3<T>(this->DDsum_ + Mat3<T>::Identity() * rho), rho, inv_var, sys);
  }
  Vec3<T> at(const RelPoseSample<T>& s, const ReducedSystem<T>& sys) const {
    Vec3<T> c = sys.ambient_sensor_uT;
    c += (s.C_nav_from_sensor - R_first_).transpose() * sys.ambient_nav_uT;
    return c;
  }

 private:
  Mat3<T> R_first_;
};

// Step 4: the sensor swings through the Earth field past the standing
// magnet; D_i = R_s,i, so D D' = I and M's e block is (wsum + rho) I.
template <typename T>
class MovingSensorAmbient : public LinearAmbient<T> {
 public:
  using typename LinearAmbient<T>::Jac;

  void add(const RelPoseSample<T>& s, T w, const Vec3<T>& r, const Jac& J) {
    this->add_about_beta0(s.C_nav_from_sensor, w, r, J, false);
  }
  bool reduce(T inv_var, ReducedSystem<T>& sys) const {
    const T wsum = this->sums_.wsum;
    const T rho = this->kEarthRidge * wsum;
    return this->reduce_with(Mat3<T>(Mat3<T>::Identity() * (wsum + rho)), rho, inv_var, sys);
  }
  Vec3<T> at(const RelPoseSample<T>& s, const ReducedSystem<T>& sys) const {
    Vec3<T> c = sys.ambient_sensor_uT;
    c += s.C_nav_from_sensor.transpose() * sys.ambient_nav_uT;
    return c;
  }
};

}  // namespace magstride
