// Load-side state estimation of a captured run (the paper's "Robot load side state
// estimation", eq. 35–43): rough estimate from the motor side (35), accelerometer to
// end-effector acceleration (41), inverse differential kinematics (37)–(40), and one kinematic
// Kalman filter + RTS smoother per joint with EM-fitted x̂_1, P_1, Q, R (42)–(43).
//
// Outputs follow the paper's step 4: q_l, q̇_l are the smoothed KKF states x̂_{j|T} of the last
// EM iteration, q̈_l is q̂̈_l of eq. (39). TCP positions p_WE are forward kinematics of the
// fused and of the rough joint estimates.
//
// Input bias (DEVIATION, EstimatorOptions::remove_input_bias): the accelerometer has a constant
// bias (ADIS1640x: up to 20 mg per axis, 0.2 m/s²) that eq. (39) passes into q̂̈_l of the
// joints the translational rows move; eq. (42) models w as white, so the only way EM can
// explain a constant input error is a large Q. Per joint the constant c is fitted by least
// squares, y(j) − S(j) ≈ a + b t_j + c t_j²/2 with S the double integral of u by eq. (42a)
// (zero start), and u − (−c) is used. The fitted value is JointFit::input_bias.
//
// Compliance (DEVIATION, EstimatorOptions::fit_compliance): eq. (35) subtracts the deflection
// z = (D̂_J s + K̂_J)⁻¹ N τ_e computed with the NOMINAL K̂_J; with the true K_J the deflection
// is (K̂_J/K_J) z, so q̂_l^o − q_l = θ z, θ = K̂_J/K_J − 1 (±30 % stiffness mismatch: θ in
// −0.23 … +0.3). z is dominated by the gravity torque, near constant on a small path, so the
// error is a near-constant offset that eq. (42) passes through (the accelerometer and the
// gyroscope see accelerations and rates, not an offset). Its varying part (inertial torques at
// the corners) is in the IDK acceleration, though: θ is fitted per joint in the same least
// squares as the input bias, y − S ≈ a + b t + c t²/2 + θ z, and the KKF measures
// y = q̂_l^o − θ z (EstimatorResult::q_l_measurement; q_l_rough stays eq. 35, the motor-only
// estimate). The fitted value is JointFit::compliance_correction.
// Measured (tests/integration/estimator_lockstep_test.cpp, TCP rms against the tracker, KKF-EM
// / motor-only): robot seed 1 0.289/0.845 mm (without the fits 0.695), the same robot with
// four other noise seeds 0.275–0.282 mm; but other robots: seed 2 1.100/1.577 (1.381 without),
// seed 3 0.967/0.859 (0.659 without), seed 5 1.036/1.447 (0.827 without). θ is identified
// only where θ·z's varying part stands out of the non-quadratic drift of S (1–2 mrad on the
// pitch joints 2, 3, 5 over the 1.3 s square): seed 1 joint 2 θ 0.258 fitted vs 0.250 true,
// seed 5 joint 2 0.260 vs −0.094. A fitted |θ_i| beyond EstimatorOptions::compliance_limit
// (0.8: a true stiffness 0.56…5× the nominal one; θ ≤ −1 is impossible) is not a stiffness
// error but z_i standing in for the drift: it is held at 0 and the least squares redone
// (JointFit::compliance_rejected). On the 1 s vcan test line (seed 2) joint 3 came out at
// θ = −1.03 and the KKF-EM estimate 5.0 mm from the tracker against 1.0 mm motor-only (0.78
// with the limit). A tighter limit hurts: at 0.5 robot seed 4's joint 2 (θ 0.507, beyond the
// ±30 % mismatch but useful) was rejected and its square went 0.72 → 1.31 mm.
//
// Accelerometer bias (DEVIATION, EstimatorOptions::fit_accel_bias): a constant bias b_S in S
// maps into q̂̈_l through A_j⁻¹ of eq. (39), which changes with the posture, so the per-joint
// constant c leaves a drift (0.2 m/s² over the 1.3 s square). b_S is fitted in the same least
// squares, shared by all joints, through H_i = the double integral of ∂q̂̈_l,i/∂b_S
// (IdkResult::qdd_per_accel_bias), and u is corrected by ∂q̂̈_l/∂b_S · b̂_S. It is not well
// identified (lockstep square: fitted (−0.01, 0.39, −0.09), true (0.07, −0.03, −0.19) m/s²) —
// it acts as a posture-dependent drift term — but it lowers the TCP error (0.331 → 0.289 mm).
// The gyro bias b_ω can be fitted the same way (fit_gyro_bias, off: it spoiled θ).
//
// Motor parameters (DEVIATION, EstimatorOptions::fit_motor_parameters, issue 19): to first
// order eq. (35)'s error is linear in the parameter errors, q̂_l^o − q_l ≈ θ z − δM z_M −
// δF z_F (− δD z_D), z_M and z_F the motor-inertia and Coulomb parts of the subtracted
// deflection (RoughEstimate::deflection_inertia, deflection_coulomb). φ_M and φ_F are fitted in
// the same least squares as θ (held at 0 beyond compliance_limit, like θ) and the KKF measures
// q̂_l^o − θ z − φ_M z_M − φ_F z_F. Seeds 1–8 of the study (run 0): mean KKF-EM/motor-only
// 0.594 → 0.466, worst 1.137 → 0.680 (JointFit::motor_inertia_term, coulomb_term).
//
// Measurement model (EstimatorOptions::kkf_model, issue 19): eq. (42b) takes y's error as white,
// but it is the smooth deflection error of eq. (35); EM run to convergence then drives R → 0 and
// returns y (seeds 1–8: mean ratio 0.58 at 60 iterations, 0.80 at 500). The default
// KkfModel::kKnownSources sets Q = σ_u² G from the input's noise while the robot rests at the
// start (u should be 0 there; G = B Bᵀ + 10⁻³ diag(B)²) and R from the rms residual of the fit
// above, and EM fits x̂_1, P_1: it converges in ~28 iterations and the estimate is the same
// at caps 0, 60 and 500 (seeds 1–8 to 1 µm). KkfModel::kColouredError (coloured_kalman.hpp)
// and KkfModel::kWhite (the paper) stay selectable. docs/estimator.md has the figures.
//
// Known IMU delay (DEVIATION, EstimatorOptions::imu_known_delay_s): an ADIS-class IMU averages
// its internal samples with a Bartlett FIR set by a register (SENS_AVG) the node is configured
// with, so its group delay is known; at the trajectory's frequencies (< 20 Hz, 3 % attenuation
// at 20 Hz for 4 taps at 819.2 SPS) the FIR is that delay. Unmodelled, eq. (39)'s q̂̈_l lags the
// rough estimate by it and the KKF fuses a late acceleration: `--realism real` seed 1, ideal
// plus the FIR alone, KKF-EM 1.50 mm against 0.66 motor-only; read 4.27 ms later, 0.22 mm.
// The alignment estimate of the latency (imu_calibration.hpp) finds it on that robot (4.28 ms)
// but reads 5.67 ms on the full `real` robot, where the transmission's hysteresis and backlash
// shift the rough estimate's phase; the known delay does not depend on that.
//
// IDK form per joint (select_idk_per_joint, off): both forms of eq. (38)–(39) and the one with
// the smaller fit residual per joint. Measured on the lockstep square: every joint's error is
// ≤ that of either form, yet the TCP is worse (0.457 vs 0.289 mm) — the accelerometer-only
// form's joint errors are coupled (they leave the IMU point's acceleration right), mixing
// forms breaks that. Kept as an option for the record.
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "ilcan/estimation/coloured_kalman.hpp"
#include "ilcan/estimation/imu_calibration.hpp"
#include "ilcan/estimation/inverse_differential_kinematics.hpp"
#include "ilcan/estimation/kinematic_kalman.hpp"
#include "ilcan/estimation/rough_estimate.hpp"
#include "ilcan/model/elastic_joint.hpp"
#include "ilcan/model/joint_trajectory.hpp"
#include "ilcan/model/robot_model.hpp"

namespace ilcan::estimation {

//! Fewest samples the estimator accepts (two Euler differences and one KKF step need 3) [-].
inline constexpr Eigen::Index kMinEstimatorSamples = 3;

//! One run on one sample grid; every series has the same number of columns M (samples).
struct EstimatorInput {
  double period_s = 0;          //!< sample period Δt [s]
  model::JointSeries q_m;       //!< motor position [rad], motor side
  model::JointSeries tau_m;     //!< motor torque (command or measured) [Nm], motor side
  model::JointSeries qdd_md;    //!< desired motor acceleration [rad/s²], motor side
  model::PointSeries f_S;       //!< accelerometer specific force in S [m/s²]
  model::PointSeries w_S;       //!< gyroscope in S [rad/s]; 3 × M or empty (fused in eq. 38–39 when idk.use_gyroscope)
};

//! Starting point of EM, per joint, in physical units.
struct KkfStart {
  double measurement_std_rad = 1e-3;       //!< √R₀: error of the rough estimate [rad]
  double acceleration_std_rad_s2 = 1.0;    //!< σ_a: Q₀ = σ_a² (B Bᵀ + 10⁻³ diag(B)²) [rad/s²]
  double position_std_rad = 1e-2;          //!< √P₁(0,0) at start [rad]
  double velocity_std_rad_s = 1e-1;        //!< √P₁(1,1) at start [rad/s]
};

//! The KKF's measurement model.
enum class KkfModel {
  kWhite,          //!< eq. (42) as printed: y = q_l + white v (kinematic_kalman.hpp)
  kColouredError,  //!< y = q_l + e + v, e first-order Gauss–Markov (coloured_kalman.hpp)
  //! eq. (42) with Q and R from the run's known error sources (file comment, "Measurement
  //! model"), EM on x̂_1, P_1 (and on what EmOptions leaves on)
  kKnownSources,
};

struct EstimatorOptions {
  RoughEstimateOptions rough;  //!< eq. (35)
  IdkOptions idk;              //!< eq. (38)–(39)
  //! eq. (43); em.max_iterations = 0 runs the KKF at `start`. Its cap and tolerance also stop
  //! the coloured model's EM.
  EmOptions em;
  KkfModel kkf_model = KkfModel::kKnownSources;  //!< measurement model of the KKF
  double error_time_s = 0.2;  //!< τ_e of the coloured error (coloured_kalman.hpp) [s]
  //! Remove the gyroscope and accelerometer biases found on the rest phases
  //! (imu_calibration.hpp) before eq. (41). Off: over seeds 1–8 the mean KKF-EM/motor-only
  //! ratio went 0.59 → 0.90 with it (the rest accelerometer bias takes up the rough estimate's
  //! orientation error at rest, which the joint least-squares bias fit handles better).
  bool calibrate_imu = false;
  //! Estimate the IMU-to-encoder latency (imu_calibration.hpp; reported in EstimatorResult::imu).
  bool estimate_imu_latency = true;
  //! Read the IMU that much later (compensation). Off: on the synchronous simulated IMU the
  //! estimate is −0.07…+0.83 ms over seeds 1–8 (true 0), and shifting by it costs more than it
  //! gains; with a real late IMU turn it on (ilcan estimate --imu-latency on).
  bool compensate_imu_latency = false;
  //! The IMU's known delay from its sample to the SYNC's TPDO [s]: the group delay of the
  //! filter the node is configured with, its internal sampling, its transport (an ADIS16400
  //! with SENS_AVG N_B taps at f_s: (N_B − 1)/f_s + 1/(2 f_s) + transport; sim::
  //! imu_configured_delay_s). The IMU is read this much later before anything else (file
  //! comment, "Known IMU delay"); the latency estimate above then reads what is left. 0 (the
  //! paper, and a synchronous IMU): nothing shifted.
  double imu_known_delay_s = 0;
  ImuCalibrationOptions imu_calibration;  //!< search range, rest length
  KkfStart start;              //!< EM's starting parameters
  //! Remove a constant bias from each joint's KKF input u = q̂̈_l before EM (file comment,
  //! "Input bias"); false is the paper's eq. (42) with u = q̂̈_l of eq. (39) as it is.
  bool remove_input_bias = true;
  //! Fit the compliance error θ and measure q̂_l^o − θ z in eq. (42b) (file comment,
  //! "Compliance"); false is eq. (42b) with y = q̂_l^o.
  bool fit_compliance = true;
  //! Also fit the motor-inertia and Coulomb parts of the deflection (file comment, "Motor
  //! parameters"): y − S ≈ … + θ z + φ_M z_M + φ_F z_F, and measure q̂_l^o − θz − φ_M z_M − φ_F z_F.
  bool fit_motor_parameters = true;
  //! Largest |θ_i| the compliance fit may return: beyond it θ_i is held at 0 and the fit
  //! redone (file comment, "Compliance"); 0: no limit.
  double compliance_limit = 0.8;
  //! Fit the accelerometer bias b_S in S jointly (file comment, "Accelerometer bias").
  bool fit_accel_bias = true;
  //! With the gyroscope fused, fit its bias b_ω in S too (file comment; off: on the lockstep
  //! square it is not identifiable next to the per-joint terms and spoils θ).
  bool fit_gyro_bias = false;
  //! With w_S given: run eq. (38)–(39) in both forms (accelerometer only, gyro-aided) and take,
  //! per joint, the one whose fit above leaves the smaller residual (file comment, "IDK form
  //! per joint"); false uses idk.use_gyroscope for all joints.
  bool select_idk_per_joint = false;
  //! With w_S given and > 0: per joint, the accelerometer-only IDK where its observability
  //! (IdkResult::accel_observability) is at least this, the gyro-aided one elsewhere (file
  //! comment, "IDK form per joint"); takes precedence over select_idk_per_joint. 0: off.
  double idk_observability_threshold = 0;
};

//! The paper's eq. (35)–(43) literally: exact sgn and desired motor acceleration in eq. (35),
//! accelerometer-only IDK with the literal increment, no input, compliance or bias fits, no
//! IMU calibration or latency compensation, the white-noise KKF of eq. (42) with EM on x̂_1,
//! P_1, Q and R.
[[nodiscard]] EstimatorOptions paper_estimator_options();

//! EM fit of one joint's KKF.
struct JointFit {
  int em_iterations = 0;                //!< M-steps done [-]
  bool converged = false;               //!< stopped by the tolerance, not the cap
  double log_likelihood = 0;            //!< final log-likelihood [-]
  std::vector<double> log_likelihood_history;  //!< per E-step, first = at the start [-]
  Eigen::Matrix2d Q{Eigen::Matrix2d::Zero()};  //!< process noise [rad², rad²/s; ·, rad²/s²]
  double R = 0;                                //!< measurement noise [rad²]
  Eigen::Vector2d x1{Eigen::Vector2d::Zero()};    //!< initial state [rad; rad/s]
  Eigen::Matrix2d P1{Eigen::Matrix2d::Zero()};    //!< initial covariance
  double input_bias = 0;  //!< bias removed from u (u used = q̂̈_l − input_bias) [rad/s²]
  double compliance_correction = 0;  //!< θ ≈ K̂_J/K_J − 1 (y used = q̂_l^o − θ z) [-]
  bool compliance_rejected = false;  //!< the fit's θ was beyond compliance_limit: held at 0
  double motor_inertia_term = 0;  //!< φ_M (fit_motor_parameters) [-]
  double coulomb_term = 0;        //!< φ_F (fit_motor_parameters) [-]
  double fit_residual_rad = 0;  //!< rms residual of the input/compliance fit [rad]
  bool gyro_idk = false;        //!< the gyro-aided IDK was used for this joint
  //! KkfModel::kKnownSources: the input's noise at rest σ_u [rad/s²];
  //! KkfModel::kColouredError: the fitted input-acceleration noise σ_a [rad/s²], the coloured
  //! error's stationary standard deviation σ_e/√(1 − φ²) [rad] and its correlation time [s]
  //! (0 with the white model).
  double acceleration_noise_std = 0;
  double coloured_error_std_rad = 0;
  double error_time_s = 0;
};

struct EstimatorResult {
  double period_s = 0;             //!< sample period [s]
  model::JointSeries q_l;          //!< fused load position x̂_{j|T}(0) [rad]
  model::JointSeries qd_l;         //!< fused load velocity x̂_{j|T}(1) [rad/s]
  model::JointSeries qdd_l;        //!< load acceleration q̂̈_l of eq. (39), the KKF input
                                   //!< (input bias removed when enabled) [rad/s²]
  model::JointSeries q_l_rough;    //!< q̂_l^o of eq. (35) [rad]
  model::JointSeries q_l_measurement;  //!< y of eq. (42b) the KKF used (q̂_l^o − θ z) [rad]
  model::JointSeries qd_l_rough;   //!< q̂̇_l^o (Euler) [rad/s]
  model::JointSeries qd_l_idk;     //!< q̂̇_l of eq. (37), integrated eq. (39) [rad/s]
  model::JointSeries q_l_std;      //!< smoothed position standard deviation √P_{j|T}(0,0) [rad]
  model::PointSeries p_WE;         //!< TCP from q_l [m]
  model::PointSeries p_WE_rough;   //!< TCP from q_l_rough [m]
  model::PointSeries pdd_WS;       //!< IMU-point acceleration of eq. (41) [m/s²]
  std::array<JointFit, model::kJoints> fit;  //!< per-joint EM fit
  Eigen::Vector3d accel_bias_S{Eigen::Vector3d::Zero()};  //!< fitted accelerometer bias b_S [m/s²]
  Eigen::Vector3d gyro_bias_S{Eigen::Vector3d::Zero()};   //!< fitted gyroscope bias b_ω [rad/s]
  ImuCalibration imu;  //!< latency and rest-phase biases removed before eq. (41)
  double imu_known_delay_s = 0;  //!< EstimatorOptions::imu_known_delay_s, applied first [s]
  model::JointVector accel_observability{model::JointVector::Zero()};  //!< IdkResult's [-]
  Eigen::VectorXd condition_number;  //!< cond(A_j A_jᵀ) per sample [-]
  double max_condition_number = 1;   //!< its maximum [-]
  std::size_t damped_samples = 0;    //!< samples where eq. (39) was damped [-]
  double rough_s = 0;   //!< time spent in eq. (35) [s]
  double idk_s = 0;     //!< time in eq. (37)–(41) [s]
  double kkf_s = 0;     //!< time in the KKF/EM of all joints [s]
  double total_s = 0;   //!< whole estimate_load_states call [s]

  [[nodiscard]] Eigen::Index samples() const noexcept { return q_l.cols(); }
};

//! Checks an input: period finite > 0; q_m, tau_m, qdd_md, f_S with the same M ≥
//! kMinEstimatorSamples columns; w_S empty or 3 × M; every value finite.
//! @throws std::invalid_argument naming the series, the sample index (and joint/axis), and the
//!         expected vs found size.
void validate_input(const EstimatorInput& in);

//! The whole pipeline. `model` must be the robot the run was on (its IMU mounting included).
//! @throws std::invalid_argument as validate_input, rough_load_estimate, kalman_smooth.
[[nodiscard]] EstimatorResult estimate_load_states(
    const model::RobotModel& model, const std::array<model::ElasticJoint, model::kJoints>& joints,
    const EstimatorInput& input, const EstimatorOptions& options = {});

//! A few lines for a person: per joint EM iterations, √R, √Q, final log-likelihood; the
//! maximum condition number and damped samples; the TCP difference fused − rough; the times.
[[nodiscard]] std::string summary(const EstimatorResult& result);

}  // namespace ilcan::estimation
