// A clone of a foot's pose error at an earlier instant (stochastic
// cloning), so that a measurement of the pose then can land now.
//
// The magnet fit measures the magnet foot's pose error at its segment's
// strongest reading, in the swing; its correction lands a few tenths of a
// second later, after ZUPTs have already corrected part of that same error
// through the position-velocity correlation. Applied to the pose now, the
// fit's error is counted twice; applied to the clone, through the
// cross-covariance carried since (Roumeliotis and Burdick 2002), each later
// update's share of it is known. Augmented state [c; x]: c is the pose
// error [pos; att] at the clone's instant, x the filter's error state, and
//   predict:  Pcx <- Pcx F'
//   update of x (H, S, innovation y): L = Pcx H' S^-1,
//             shift += L y, Pcc -= L H Pcx', Pcx -= L H P
// where shift is how far those updates have moved the estimate of the pose
// then (the fit's innovation was taken against the pose before them).
#pragma once

#include "common/eigen.h"

namespace magstride {

template <typename T, int N>
struct PoseClone {
  using Mat6 = Eigen::Matrix<T, 6, 6>;
  using Vec6 = Eigen::Matrix<T, 6, 1>;
  bool active = false;
  Mat6 Pcc = Mat6::Zero();                      // the clone's covariance
  Eigen::Matrix<T, 6, N> Pcx = Eigen::Matrix<T, 6, N>::Zero();  // clone x filter state
  Vec6 shift = Vec6::Zero();                    // the later updates' change of the pose then

  // rows: the filter covariance's position and attitude rows.
  void take(const Eigen::Matrix<T, 6, N>& rows, int pos, int att) {
    Pcx = rows;
    Pcc.template leftCols<3>() = rows.template middleCols<3>(pos);
    Pcc.template rightCols<3>() = rows.template middleCols<3>(att);
    shift.setZero();
    active = true;
  }
  // An update of the filter: PcxHt = Pcx H', L = PcxHt S^-1, Pb = H P
  // (before the update), y its innovation.
  template <int M>
  void update(const Eigen::Matrix<T, 6, M>& L, const Eigen::Matrix<T, 6, M>& PcxHt,
              const Eigen::Matrix<T, M, N>& Pb, const Eigen::Matrix<T, M, 1>& y) {
    if (!active) return;
    shift += L.lazyProduct(y);
    Pcc -= L.lazyProduct(PcxHt.transpose());
    Pcc = T(0.5) * (Pcc + Pcc.transpose()).eval();
    Pcx -= L.lazyProduct(Pb);
  }
};

}  // namespace magstride
