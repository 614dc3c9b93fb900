// The estimation pipeline of eq. (35)–(43). See load_estimator.hpp.
#include "ilcan/estimation/load_estimator.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>
#include <string>

#include "ilcan/model/kinematics.hpp"

namespace ilcan::estimation {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

template <class Series>
void check_finite(const Series& s, const char* name) {
  for (Eigen::Index j = 0; j < s.cols(); ++j) {
    for (Eigen::Index i = 0; i < s.rows(); ++i) {
      if (!std::isfinite(s(i, j))) {
        throw std::invalid_argument("estimate_load_states: " + std::string(name) +
                                    " is not finite at sample " + std::to_string(j) + ", row " +
                                    std::to_string(i) + " (" + std::to_string(s(i, j)) + ")");
      }
    }
  }
}

void check_cols(Eigen::Index found, Eigen::Index expected, const char* name) {
  if (found != expected) {
    throw std::invalid_argument("estimate_load_states: " + std::string(name) + " has " +
                                std::to_string(found) + " samples; expected " +
                                std::to_string(expected) + " (as q_m)");
  }
}

model::PointSeries tcp_positions(const model::RobotModel& m, model::ModelWorkspace& ws,
                                 const model::JointSeries& q) {
  model::PointSeries p(3, q.cols());
  for (Eigen::Index j = 0; j < q.cols(); ++j) {
    p.col(j) = model::pose_WE(m, ws, q.col(j)).translation();
  }
  return p;
}

// Input bias, compliance and accelerometer bias of load_estimator.hpp: one least squares over
// all joints, per joint i
//   y_i − S_i ≈ a_i + b_i t + c_i t²/2 + θ_i z_i + H_i β + G_i γ,
// S_i the double integral of u_i and H_i (1 × 3) the one of ∂q̂̈_l,i/∂b_S by eq. (42a) from zero,
// G_i the single integral of ∂q̂̇_l,i/∂b_ω; β = b_S and γ = b_ω shared. Disabled parameters are held at zero. The normal equations are Jacobi-scaled
// (t²/2 reaches 50 s² on a 10 s run, z is ~1e-3 rad).
struct InputFit {
  std::array<double, model::kJoints> c{};      //!< c_i [rad/s²]
  std::array<double, model::kJoints> theta{};  //!< θ_i [-]
  Eigen::Vector3d accel_bias_S{Eigen::Vector3d::Zero()};  //!< β [m/s²]
  Eigen::Vector3d gyro_bias_S{Eigen::Vector3d::Zero()};   //!< γ [rad/s]
  std::array<double, model::kJoints> residual_rms{};  //!< per joint rms of the fit residual [rad]
  std::array<bool, model::kJoints> theta_rejected{};  //!< |θ_i| came out beyond the limit
  std::array<double, model::kJoints> phi_M{};  //!< motor-inertia term φ_M,i [-]
  std::array<double, model::kJoints> phi_F{};  //!< Coulomb term φ_F,i [-]
};

constexpr int kLocal = 6;                                   // a, b, c, θ, φ_M, φ_F
constexpr int kShared = 6;                                  // β, γ
constexpr int kFitParams = kShared + kLocal * model::kJoints;  // shared, then per joint

InputFit fit_inputs(double dt, const model::JointSeries& Y, const model::JointSeries& U,
                    const model::JointSeries& Z, const model::JointSeries& ZM,
                    const model::JointSeries& ZF, const Eigen::MatrixXd* sens,
                    const Eigen::MatrixXd* sens_gyro, bool fit_c, bool fit_theta,
                    bool fit_motor, double theta_limit) {
  using Vec = Eigen::Matrix<double, kShared + kLocal, 1>;
  using Mat = Eigen::Matrix<double, kShared + kLocal, kShared + kLocal>;
  using Big = Eigen::Matrix<double, kFitParams, kFitParams>;
  const Eigen::Index n = Y.cols();
  Big Nn = Big::Zero();
  std::array<double, model::kJoints> yy{};  // Σ target² per joint
  std::array<Eigen::Matrix<double, kShared + kLocal, kShared + kLocal>, model::kJoints> Nis;
  std::array<Eigen::Matrix<double, kShared + kLocal, 1>, model::kJoints> ris;
  Eigen::Matrix<double, kFitParams, 1> rr = Eigen::Matrix<double, kFitParams, 1>::Zero();
  for (int i = 0; i < model::kJoints; ++i) {
    Mat Ni = Mat::Zero();
    Vec ri = Vec::Zero();
    double P = 0, V = 0;  // S_i(j) and its velocity
    Eigen::Vector3d HP = Eigen::Vector3d::Zero(), HV = Eigen::Vector3d::Zero();
    Eigen::Vector3d GP = Eigen::Vector3d::Zero();
    for (Eigen::Index j = 0; j < n; ++j) {
      const double t = static_cast<double>(j) * dt;
      Vec phi;
      phi << HP, GP, 1.0, t, fit_c ? 0.5 * t * t : 0.0, fit_theta ? Z(i, j) : 0.0,
          fit_motor ? ZM(i, j) : 0.0, fit_motor ? ZF(i, j) : 0.0;
      Ni.selfadjointView<Eigen::Lower>().rankUpdate(phi);
      ri += phi * (Y(i, j) - P);
      yy[static_cast<std::size_t>(i)] += (Y(i, j) - P) * (Y(i, j) - P);
      P += V * dt + 0.5 * dt * dt * U(i, j);
      V += dt * U(i, j);
      if (sens) {
        const Eigen::Vector3d g = sens->block<3, 1>(3 * i, j);
        HP += HV * dt + 0.5 * dt * dt * g;
        HV += dt * g;
      }
      if (sens_gyro) GP += dt * sens_gyro->block<3, 1>(3 * i, j);
    }
    Ni = Ni.selfadjointView<Eigen::Lower>();
    Nis[static_cast<std::size_t>(i)] = Ni;
    ris[static_cast<std::size_t>(i)] = ri;
    const int o = kShared + kLocal * i;
    Nn.topLeftCorner<kShared, kShared>() += Ni.topLeftCorner<kShared, kShared>();
    Nn.block<kShared, kLocal>(0, o) = Ni.topRightCorner<kShared, kLocal>();
    Nn.block<kLocal, kShared>(o, 0) = Ni.bottomLeftCorner<kLocal, kShared>();
    Nn.block<kLocal, kLocal>(o, o) = Ni.bottomRightCorner<kLocal, kLocal>();
    rr.head<kShared>() += ri.head<kShared>();
    rr.segment<kLocal>(o) = ri.tail<kLocal>();
  }
  // Jacobi scaling; a parameter without data (disabled) gets a unit diagonal and stays 0.
  const auto drop = [&](int k) {
    Nn.row(k).setZero();
    Nn.col(k).setZero();
    Nn(k, k) = 1;
    rr(k) = 0;
  };
  const auto solve = [&] {
    Eigen::Matrix<double, kFitParams, 1> d;
    for (int k = 0; k < kFitParams; ++k) {
      if (!(Nn(k, k) > 0)) drop(k);
      d(k) = 1.0 / std::sqrt(Nn(k, k));
    }
    const Big Ns = d.asDiagonal() * Nn * d.asDiagonal();
    return Eigen::Matrix<double, kFitParams, 1>(
        d.cwiseProduct(Ns.ldlt().solve(d.cwiseProduct(rr))));
  };
  Eigen::Matrix<double, kFitParams, 1> x = solve();
  InputFit fit;
  // A θ_i beyond the limit is not a stiffness error but the fit using z_i for something else
  // (on a short run z_i is nearly its static part, collinear with a_i): held at 0, refitted.
  for (int pass = 0; fit_theta && theta_limit > 0 && x.allFinite() && pass < model::kJoints;
       ++pass) {
    bool again = false;
    for (int i = 0; i < model::kJoints; ++i) {
      for (int k = kShared + kLocal * i + 3; k < kShared + kLocal * (i + 1); ++k) {
        if (Nn(k, k) != 1 && std::abs(x(k)) > theta_limit) {
          drop(k);
          if (k == kShared + kLocal * i + 3) fit.theta_rejected[static_cast<std::size_t>(i)] = true;
          again = true;
        }
      }
    }
    if (!again) break;
    x = solve();
  }
  if (!x.allFinite()) return fit;
  fit.accel_bias_S = x.head<3>();
  fit.gyro_bias_S = x.segment<3>(3);
  for (int i = 0; i < model::kJoints; ++i) {
    fit.c[static_cast<std::size_t>(i)] = x(kShared + kLocal * i + 2);
    fit.theta[static_cast<std::size_t>(i)] = x(kShared + kLocal * i + 3);
    fit.phi_M[static_cast<std::size_t>(i)] = x(kShared + kLocal * i + 4);
    fit.phi_F[static_cast<std::size_t>(i)] = x(kShared + kLocal * i + 5);
    Vec xi;
    xi << x.head<kShared>(), x.segment<kLocal>(kShared + kLocal * i);
    const auto ui = static_cast<std::size_t>(i);
    const double rss = yy[ui] - 2.0 * xi.dot(ris[ui]) + xi.dot(Nis[ui] * xi);
    fit.residual_rms[ui] = std::sqrt(std::max(rss, 0.0) / static_cast<double>(std::max<Eigen::Index>(n, 1)));
  }
  return fit;
}

}  // namespace

EstimatorOptions paper_estimator_options() {
  EstimatorOptions o;
  o.rough.motor_acceleration = MotorAcceleration::kDesired;
  o.rough.coulomb_sign = CoulombSign::kExact;
  o.idk.literal_increment = true;
  o.idk.use_gyroscope = false;
  o.remove_input_bias = false;
  o.fit_compliance = false;
  o.fit_accel_bias = false;
  o.fit_gyro_bias = false;
  o.select_idk_per_joint = false;
  o.fit_motor_parameters = false;
  o.kkf_model = KkfModel::kWhite;
  o.calibrate_imu = false;
  o.estimate_imu_latency = false;
  return o;
}

void validate_input(const EstimatorInput& in) {
  if (!(in.period_s > 0) || !std::isfinite(in.period_s)) {
    throw std::invalid_argument("estimate_load_states: period " + std::to_string(in.period_s) +
                                " s; expected a finite period > 0");
  }
  const Eigen::Index n = in.q_m.cols();
  if (n < kMinEstimatorSamples) {
    throw std::invalid_argument("estimate_load_states: q_m has " + std::to_string(n) +
                                " samples; expected at least " +
                                std::to_string(kMinEstimatorSamples));
  }
  check_cols(in.tau_m.cols(), n, "tau_m");
  check_cols(in.qdd_md.cols(), n, "qdd_md");
  check_cols(in.f_S.cols(), n, "f_S");
  if (in.w_S.cols() != 0) check_cols(in.w_S.cols(), n, "w_S (when given)");
  check_finite(in.q_m, "q_m");
  check_finite(in.tau_m, "tau_m");
  check_finite(in.qdd_md, "qdd_md");
  check_finite(in.f_S, "f_S");
  check_finite(in.w_S, "w_S");
}

EstimatorResult estimate_load_states(const model::RobotModel& model,
                                     const std::array<model::ElasticJoint, model::kJoints>& joints,
                                     const EstimatorInput& input,
                                     const EstimatorOptions& options) {
  const auto t_start = Clock::now();
  validate_input(input);
  const double dt = input.period_s;
  const Eigen::Index n = input.q_m.cols();
  const auto T = static_cast<std::size_t>(n);
  EstimatorResult r;
  r.period_s = dt;

  // Eq. (35).
  auto t0 = Clock::now();
  RoughEstimate rough =
      rough_load_estimate(joints, dt, input.q_m, input.tau_m, input.qdd_md, options.rough);
  r.rough_s = seconds_since(t0);

  // Eq. (37)–(41).
  t0 = Clock::now();
  model::ModelWorkspace ws(model);
  // IMU latency and biases (imu_calibration.hpp), from the trace itself.
  model::PointSeries f_S = input.f_S;
  model::PointSeries w_S = input.w_S;
  // The known delay of the IMU's configured filter (file comment, "Known IMU delay").
  if (!(options.imu_known_delay_s >= 0) || options.imu_known_delay_s > 0.1)
    throw std::invalid_argument("estimator: imu_known_delay_s must be in [0, 0.1] s, found " +
                                std::to_string(options.imu_known_delay_s));
  if (options.imu_known_delay_s > 0) {
    f_S = shifted(f_S, options.imu_known_delay_s / dt);
    if (w_S.cols() == n) w_S = shifted(w_S, options.imu_known_delay_s / dt);
  }
  r.imu_known_delay_s = options.imu_known_delay_s;
  if (options.calibrate_imu || options.estimate_imu_latency) {
    ImuCalibrationOptions co = options.imu_calibration;
    co.biases_at_rest = true;  // measured always (reported); removed only when calibrate_imu
    co.latency = options.estimate_imu_latency;
    co.compensate = options.compensate_imu_latency;
    r.imu = calibrate_imu(model, ws, dt, rough.q_l, rough.qd_l, input.qdd_md, f_S, w_S, co);
    r.imu.compensated = r.imu.latency_estimated && options.compensate_imu_latency;
    r.imu.biases_removed = options.calibrate_imu && r.imu.rest_samples > 0;
    const double L = options.compensate_imu_latency ? r.imu.latency_s / dt : 0.0;
    if (L != 0) {
      f_S = shifted(f_S, L);
      if (w_S.cols() == n) w_S = shifted(w_S, L);
    }
    if (options.calibrate_imu) {
      f_S.colwise() -= r.imu.accel_bias_S;
      if (w_S.cols() == n) w_S.colwise() -= r.imu.gyro_bias_S;
    }
  }
  IdkOptions idk_options = options.idk;
  idk_options.bias_sensitivity =
      idk_options.bias_sensitivity || options.fit_accel_bias || options.fit_gyro_bias;
  const IdkResult idk =
      inverse_differential_kinematics(model, ws, dt, rough.q_l, rough.qd_l, f_S, w_S,
                                      idk_options);
  // Per-joint choice between the two IDK forms (load_estimator.hpp, "IDK form per joint").
  const bool have_gyro = input.w_S.cols() == n && n > 0;
  const bool by_observability = options.idk_observability_threshold > 0 && have_gyro;
  const bool select = (options.select_idk_per_joint || by_observability) && have_gyro;
  IdkResult idk_other;
  if (select) {
    IdkOptions o = idk_options;
    o.use_gyroscope = !o.use_gyroscope;
    idk_other = inverse_differential_kinematics(model, ws, dt, rough.q_l, rough.qd_l, f_S, w_S, o);
  }
  r.idk_s = seconds_since(t0);

  // Eq. (42)–(43), one joint at a time.
  t0 = Clock::now();
  const KalmanModel kkf = kinematic_model(dt);
  r.q_l.resize(model::kJoints, n);
  r.qd_l.resize(model::kJoints, n);
  r.q_l_std.resize(model::kJoints, n);
  Eigen::VectorXd y(n);
  Eigen::VectorXd u(n);
  r.q_l_measurement.resize(model::kJoints, n);
  const KkfStart& s = options.start;
  KalmanParams start;
  start.R = s.measurement_std_rad * s.measurement_std_rad;
  const Matrix2d BBt = kkf.B * kkf.B.transpose();
  start.Q = s.acceleration_std_rad_s2 * s.acceleration_std_rad_s2 *
            (BBt + 1e-3 * Eigen::Vector2d(BBt.diagonal()).asDiagonal().toDenseMatrix());
  const Matrix2d q_shape = start.Q / (s.acceleration_std_rad_s2 * s.acceleration_std_rad_s2);
  start.P1 = Eigen::Vector2d(s.position_std_rad * s.position_std_rad,
                             s.velocity_std_rad_s * s.velocity_std_rad_s)
                 .asDiagonal();
  // Input bias, compliance and accelerometer bias (load_estimator.hpp): z = q_m/N − q̂_l^o is
  // the deflection eq. (35) subtracted.
  model::JointSeries Z(model::kJoints, n);
  for (int i = 0; i < model::kJoints; ++i)
    Z.row(i) = input.q_m.row(i) / joints[static_cast<std::size_t>(i)].gear_ratio -
               rough.q_l.row(i);
  const bool any_fit =
      options.remove_input_bias || options.fit_compliance || options.fit_accel_bias;
  const auto fit_of = [&](const IdkResult& src) {
    const bool gyro_fit = options.fit_gyro_bias && src.qd_per_gyro_bias.cols() == n;
    return any_fit ? fit_inputs(dt, rough.q_l, src.qdd_l, Z, rough.deflection_inertia,
                                rough.deflection_coulomb,
                                options.fit_accel_bias ? &src.qdd_per_accel_bias : nullptr,
                                gyro_fit ? &src.qd_per_gyro_bias : nullptr,
                                options.remove_input_bias, options.fit_compliance,
                                options.fit_motor_parameters, options.compliance_limit)
                   : InputFit{};
  };
  const InputFit fit_main = fit_of(idk);
  const InputFit fit_other = select ? fit_of(idk_other) : InputFit{};
  r.accel_bias_S = fit_main.accel_bias_S;
  r.gyro_bias_S = fit_main.gyro_bias_S;
  r.qdd_l.resize(model::kJoints, n);
  r.qd_l_idk.resize(model::kJoints, n);
  std::size_t rest_samples = 0;  // leading samples with no desired motion
  while (rest_samples < T && input.qdd_md.col(static_cast<Eigen::Index>(rest_samples)).isZero(0.0))
    ++rest_samples;
  for (int i = 0; i < model::kJoints; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    // Observability is that of the accelerometer-only form (idk, or idk_other when idk is the
    // gyro-aided one).
    const bool main_is_gyro = idk_options.use_gyroscope;
    const double obs = (main_is_gyro ? idk_other : idk).accel_observability(i);
    const bool want_gyro = obs < options.idk_observability_threshold;
    const bool take_other = by_observability
                                ? (want_gyro != main_is_gyro)
                                : select && fit_other.residual_rms[ui] < fit_main.residual_rms[ui];
    if (by_observability || select) r.accel_observability(i) = obs;
    const IdkResult& idk_i = take_other ? idk_other : idk;
    const InputFit& in_fit = take_other ? fit_other : fit_main;
    const bool gyro_fit = options.fit_gyro_bias && idk_i.qd_per_gyro_bias.cols() == n;
    y = rough.q_l.row(i).transpose() - in_fit.theta[ui] * Z.row(i).transpose() -
        in_fit.phi_M[ui] * rough.deflection_inertia.row(i).transpose() -
        in_fit.phi_F[ui] * rough.deflection_coulomb.row(i).transpose();
    u = idk_i.qdd_l.row(i).transpose();
    u.array() += in_fit.c[ui];
    if (options.fit_accel_bias) {
      u += (in_fit.accel_bias_S.transpose() * idk_i.qdd_per_accel_bias.middleRows<3>(3 * i))
               .transpose();
    }
    double qd0_correction = 0;  // initial velocity change from γ [rad/s]
    if (gyro_fit) {
      // The velocity change G'(j) γ as an input change (its difference), eq. (42a).
      const auto Sg = idk_i.qd_per_gyro_bias.middleRows<3>(3 * i);
      qd0_correction = Sg.col(0).dot(in_fit.gyro_bias_S);
      for (Eigen::Index j = 0; j + 1 < n; ++j)
        u(j) += (Sg.col(j + 1) - Sg.col(j)).dot(in_fit.gyro_bias_S) / dt;
    }
    const double bias = -in_fit.c[ui];
    r.qdd_l.row(i) = u.transpose();
    r.qd_l_idk.row(i) = idk_i.qd_l.row(i);
    r.q_l_measurement.row(i) = y.transpose();
    KalmanParams p0 = start;
    p0.x1 << y(0), idk_i.qd_l(i, 0) + qd0_correction;
    EmOptions em_known = options.em;
    double known_sigma_u = s.acceleration_std_rad_s2;  // σ_u of kKnownSources [rad/s²]
    if (options.kkf_model == KkfModel::kKnownSources) {
      // Q: the input's noise while the robot rests (u should be 0 there), as acceleration
      // noise σ_u² G; R: the rms residual of the input/compliance fit (how far y and the double
      // integral of u disagree once the fitted terms are out).
      if (rest_samples >= 20) {
        const double su2 = u.segment(5, static_cast<Eigen::Index>(rest_samples) - 10).squaredNorm() /
                           static_cast<double>(rest_samples - 10);
        if (su2 > 0) p0.Q = su2 * q_shape;
        known_sigma_u = std::sqrt(su2);
      }
      if (any_fit && in_fit.residual_rms[ui] > 0) p0.R = in_fit.residual_rms[ui] * in_fit.residual_rms[ui];
      // Measured over seeds 1–8 (mean KKF-EM/motor-only, EM to 1e-9/sample): EM on x̂_1, P_1
      // only 0.594; also on σ_a² (Q = σ_a² G) 0.639; also on R 0.608.
      em_known.estimate_Q = false;
      em_known.estimate_R = false;
    }
    JointFit& jf = r.fit[static_cast<std::size_t>(i)];
    if (options.kkf_model == KkfModel::kColouredError) {
      const ColouredModel cm = coloured_model(dt, options.error_time_s);
      const double phi = cm.A(2, 2);
      ColouredParams c0;
      c0.x1 << y(0), idk_i.qd_l(i, 0) + qd0_correction, 0.0;
      c0.P1 = Eigen::Vector3d(s.position_std_rad * s.position_std_rad,
                              s.velocity_std_rad_s * s.velocity_std_rad_s,
                              s.measurement_std_rad * s.measurement_std_rad)
                  .asDiagonal();
      c0.sigma_a2 = s.acceleration_std_rad_s2 * s.acceleration_std_rad_s2;
      c0.sigma_e2 = s.measurement_std_rad * s.measurement_std_rad * (1.0 - phi * phi);
      c0.R = 1e-2 * s.measurement_std_rad * s.measurement_std_rad;
      ColouredEmOptions ce;
      ce.max_iterations = options.em.max_iterations;
      ce.tolerance_per_sample = options.em.tolerance_per_sample;
      ce.min_variance = options.em.min_variance;
      const ColouredFit fit = fit_coloured_em(cm, c0, y.data(), u.data(), T, ce);
      jf.em_iterations = fit.iterations;
      jf.converged = fit.converged;
      jf.log_likelihood = fit.log_likelihood.back();
      jf.log_likelihood_history = fit.log_likelihood;
      jf.Q = fit.params.sigma_a2 * cm.G;
      jf.R = fit.params.R;
      jf.x1 = fit.params.x1.head<2>();
      jf.P1 = fit.params.P1.topLeftCorner<2, 2>();
      jf.acceleration_noise_std = std::sqrt(fit.params.sigma_a2);
      jf.coloured_error_std_rad = std::sqrt(fit.params.sigma_e2 / (1.0 - phi * phi));
      jf.error_time_s = options.error_time_s;
      for (std::size_t t = 0; t < T; ++t) {
        const auto j = static_cast<Eigen::Index>(t);
        r.q_l(i, j) = fit.smoother.x_smooth[t](0);
        r.qd_l(i, j) = fit.smoother.x_smooth[t](1);
        r.q_l_std(i, j) = std::sqrt(std::max(fit.smoother.P_smooth[t](0, 0), 0.0));
      }
    } else {
      EmOptions em = em_known;
      if (em.q_form == EmOptions::QForm::kScaledShape) em.q_shape = q_shape;
      const EmFit fit = fit_em(kkf, p0, y.data(), u.data(), T, em);
      jf.em_iterations = fit.iterations;
      jf.converged = fit.converged;
      jf.log_likelihood = fit.log_likelihood.back();
      jf.log_likelihood_history = fit.log_likelihood;
      jf.Q = fit.params.Q;
      jf.R = fit.params.R;
      jf.x1 = fit.params.x1;
      jf.P1 = fit.params.P1;
      if (options.kkf_model == KkfModel::kKnownSources) jf.acceleration_noise_std = known_sigma_u;
      for (std::size_t t = 0; t < T; ++t) {
        const auto j = static_cast<Eigen::Index>(t);
        r.q_l(i, j) = fit.smoother.x_smooth[t](0);
        r.qd_l(i, j) = fit.smoother.x_smooth[t](1);
        r.q_l_std(i, j) = std::sqrt(std::max(fit.smoother.P_smooth[t](0, 0), 0.0));
      }
    }
    jf.input_bias = bias;
    jf.compliance_correction = in_fit.theta[ui];
    jf.compliance_rejected = in_fit.theta_rejected[ui];
    jf.motor_inertia_term = in_fit.phi_M[ui];
    jf.coulomb_term = in_fit.phi_F[ui];
    jf.fit_residual_rad = in_fit.residual_rms[ui];
    jf.gyro_idk = take_other ? !idk_options.use_gyroscope : idk_options.use_gyroscope;
    jf.gyro_idk = jf.gyro_idk && have_gyro;
  }
  r.kkf_s = seconds_since(t0);

  if (!select) r.accel_observability = idk.accel_observability;
  r.pdd_WS = idk.pdd_WS;
  r.condition_number = idk.condition_number;
  r.max_condition_number = idk.max_condition_number;
  r.damped_samples = idk.damped_samples;
  r.p_WE = tcp_positions(model, ws, r.q_l);
  r.p_WE_rough = tcp_positions(model, ws, rough.q_l);
  r.q_l_rough = std::move(rough.q_l);
  r.qd_l_rough = std::move(rough.qd_l);
  r.total_s = seconds_since(t_start);
  return r;
}

std::string summary(const EstimatorResult& r) {
  std::ostringstream o;
  char line[480];
  std::snprintf(line, sizeof line, "load-side estimate: %ld samples at %.6g s\n",
                static_cast<long>(r.samples()), r.period_s);
  o << line;
  for (int i = 0; i < model::kJoints; ++i) {
    const JointFit& f = r.fit[static_cast<std::size_t>(i)];
    std::snprintf(line, sizeof line,
                  "  joint %d: EM %d iterations (%s), log-likelihood %.6g, sqrt(R) %.3g rad, "
                  "sqrt(Q) diag %.3g rad, %.3g rad/s, input bias %.3g rad/s^2, compliance "
                  "correction %.3g, motor inertia %.3g, Coulomb %.3g, accelerometer "
                  "observability %.2f, IDK %s\n",
                  i + 1, f.em_iterations, f.converged ? "converged" : "iteration cap",
                  f.log_likelihood, std::sqrt(f.R), std::sqrt(std::max(f.Q(0, 0), 0.0)),
                  std::sqrt(std::max(f.Q(1, 1), 0.0)), f.input_bias, f.compliance_correction,
                  f.motor_inertia_term, f.coulomb_term, r.accel_observability(i), f.gyro_idk ? "gyro-aided" : "accelerometer only");
    o << line;
  }
  double rms = 0;
  double worst = 0;
  if (r.p_WE.cols() > 0) {
    const Eigen::VectorXd d = (r.p_WE - r.p_WE_rough).colwise().norm();
    rms = std::sqrt(d.squaredNorm() / static_cast<double>(d.size()));
    worst = d.maxCoeff();
  }
  std::snprintf(line, sizeof line,
                "  IMU: known delay %.3f ms read later; latency %.3f ms (%s), rest-phase biases (%s) gyro (%.5f, %.5f, %.5f) rad/s, "
                "accelerometer (%.4f, %.4f, %.4f) m/s^2 from %zu samples\n",
                1e3 * r.imu_known_delay_s, 1e3 * r.imu.latency_s, !r.imu.latency_estimated ? "not estimated" : r.imu.compensated ? "estimated, compensated" : "estimated, not compensated",
                r.imu.biases_removed ? "removed" : "measured, not removed",
                r.imu.gyro_bias_S(0), r.imu.gyro_bias_S(1), r.imu.gyro_bias_S(2),
                r.imu.accel_bias_S(0), r.imu.accel_bias_S(1), r.imu.accel_bias_S(2),
                r.imu.rest_samples);
  o << line;
  std::snprintf(line, sizeof line,
                "  inverse differential kinematics: max cond(A A^T) %.3g, %zu damped samples\n"
                "  TCP fused - rough: rms %.3f mm, max %.3f mm\n"
                "  time: rough %.1f ms, IDK %.1f ms, KKF+EM %.1f ms, total %.1f ms\n",
                r.max_condition_number, r.damped_samples, 1e3 * rms, 1e3 * worst, 1e3 * r.rough_s,
                1e3 * r.idk_s, 1e3 * r.kkf_s, 1e3 * r.total_s);
  o << line;
  return o.str();
}

}  // namespace ilcan::estimation
