within UVCosim.Controllers;
block NussbaumObserver "Nussbaum-type state observer of the proposed scheme, eq. (7), (9), (10) (FMU NussbaumObserver)"
  extends UVCosim.Data.NussbaumObserverData;
  parameter UVCosim.Data.ControllerVehicleData vehicle "vehicle matrices (D1), those the FMU carries";
  parameter Real smoothing(min = 0) = 0 "not an FMU parameter: width w (m, rad) of the smoothed sign(Delta1) and sig(Delta1, p) terms, x (x^2 + w^2)^((p - 1)/2) (0: the law exactly, as the FMU); > 0 only for a stiff solver's reference (docs/modelica.md)";

  UVCosim.Interfaces.RealInput eta_meas[6](unit = {"m", "m", "m", "rad", "rad", "rad"}) "measured pose [x, y, z, phi, theta, psi]";
  UVCosim.Interfaces.RealInput u[8](each unit = "N") "applied thruster forces (the same u the plant receives)";
  UVCosim.Interfaces.RealInput F_hat[6](unit = {"m/s2", "m/s2", "m/s2", "rad/s2", "rad/s2", "rad/s2"}) "shared network output W_hat Phi from the controller (D3)";
  UVCosim.Interfaces.RealOutput x1_hat[6](unit = {"m", "m", "m", "rad", "rad", "rad"}) "estimate of x1 = eta";
  UVCosim.Interfaces.RealOutput x2_hat[6](unit = {"m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"}) "estimate of x2 = eta_dot - T1 eta";
  UVCosim.Interfaces.RealOutput eta_dot_hat[6](unit = {"m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"}) "velocity estimate x2_hat + T1 x1_hat (eta frame)";
  UVCosim.Interfaces.RealOutput nu_hat[6](unit = {"m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"}) "body velocity estimate J(eta_meas)^-1 eta_dot_hat";
  UVCosim.Interfaces.RealOutput xi_1[6] "Nussbaum argument xi1 = k4 q1 (10)";
  UVCosim.Interfaces.RealOutput xi_2[6] "Nussbaum argument xi2 = k6 (Delta1 + q2) (10)";
  UVCosim.Interfaces.RealOutput delta_1[6](unit = {"m", "m", "m", "rad", "rad", "rad"}) "output estimation error Delta1 = eta_meas - x1_hat";

  Real q1[6] "integral of sig(Delta1, alpha) (10)";
  Real q2[6] "integral of (L1 - T1) Delta1 + f1 (10)";
  Real f1[6] "observer correction f1 (9)";
  Real f2[6] "observer correction f2 (9)";
  Real p_t "p1(t) = p2(t) = p0 + tanh(t / p_tau) (9), typo 5";
  Real drive[6](unit = {"m/s2", "m/s2", "m/s2", "rad/s2", "rad/s2", "rad/s2"}) "F_hat + E(eta_meas) u";

protected
  parameter Real MinvB[6, 8] = if vehicle_model == UVCosim.Types.VehicleModel.truth then vehicle.MinvB_truth else vehicle.MinvB_nominal "M^-1 B (D1)";
  // (T1^2 + I) P1 P2^-1 of f2 (9), diagonal; 7.25 with the paper's values (typo 6)
  parameter Real f2_gain[6] = {(T1[i] ^ 2 + 1.0) * P1[i] / P2[i] for i in 1:6};
  Real sig_alpha[6] "sig(Delta1, alpha)";

initial equation
  // D2 from the start parameter (issue 24): x1_hat = x1_hat0 (= eta_meas(t0) when the plant starts there:
  // Delta1(0) = 0, xi2(0) = 0 as Lemma 1 needs), x2_hat = -T1 x1_hat0, q = 0; no input is read at t0
  x1_hat = x1_hat0;
  x2_hat = -T1 .* x1_hat0;
  q1 = zeros(6);
  q2 = zeros(6);

equation
  assert(min(T1) > 0 and min(P1) > 0 and min(P2) > 0, "NussbaumObserver: T1, P1, P2 must be > 0 (positive-definite diagonal, (3), (9))");
  assert(alpha > 0 and alpha < 1 and obs_gamma1 > 0 and obs_gamma1 < 1 and obs_gamma2 > 1, "NussbaumObserver: need alpha, obs_gamma1 in (0, 1) and obs_gamma2 > 1 (9), got alpha = " + String(alpha) + ", obs_gamma1 = " + String(obs_gamma1) + ", obs_gamma2 = " + String(obs_gamma2));
  assert(p0 > 0 and p_tau > 0, "NussbaumObserver: p0 = " + String(p0) + " and p_tau = " + String(p_tau) + " s must be > 0 (9)");
  delta_1 = eta_meas - x1_hat;
  sig_alpha = sigSmooth(delta_1, alpha, smoothing);
  xi_1 = k4 * q1;
  xi_2 = k6 * (delta_1 + q2);
  p_t = p0 + tanh(time / p_tau);
  // (9): f1 = k0 q1 + k1 sig(D1, gamma1) + k2 D1 + k3 sig(D1, gamma2) - p(t) (a1 N(xi1) - 1), N(xi) = xi^2 cos(xi)
  f1 = k0 * q1 + k1 * sigSmooth(delta_1, obs_gamma1, smoothing) + k2 * delta_1 + k3 * sigSmooth(delta_1, obs_gamma2, smoothing) - p_t * {a1 * xi_1[i] ^ 2 * cos(xi_1[i]) - 1.0 for i in 1:6};
  //      f2 = (T1^2 + 1) P1/P2 sig(D1, alpha) + k5 sign(D1) - p(t) (a2 N(xi2) - 1)
  f2 = f2_gain .* sig_alpha + k5 * sigSmooth(delta_1, 0.0, smoothing) - p_t * {a2 * xi_2[i] ^ 2 * cos(xi_2[i]) - 1.0 for i in 1:6};
  // D1, D3: E(eta_meas) u = J(eta_meas) M^-1 B u, plus the controller's network output (0 with share_W = false)
  drive = (if share_W then F_hat else zeros(6)) + UVCosim.Functions.kinematics(eta_meas, MinvB * u);
  // (7) and (10)
  der(x1_hat) = T1 .* x1_hat + x2_hat + L1 .* delta_1 + f1;
  der(x2_hat) = -T1 .* T1 .* x1_hat - T1 .* x2_hat + drive + L2 .* delta_1 + f2;
  der(q1) = sig_alpha;
  der(q2) = (L1 - T1) .* delta_1 + f1;
  eta_dot_hat = x2_hat + T1 .* x1_hat;
  nu_hat = UVCosim.Functions.bodyVelocity(eta_meas, eta_dot_hat);
  annotation(Documentation(info = "<html>
<p>Estimates x2 = eta_dot - T1 eta from the measured pose alone (paper eq. 7, 9, 10), per DOF with
scalar gains: Delta1 = eta_meas - x1_hat, xi1 = k4 q1, xi2 = k6 (Delta1 + q2), N(xi) = xi^2 cos(xi),
p(t) = p0 + tanh(t / p_tau); dx1_hat/dt = T1 x1_hat + x2_hat + L1 Delta1 + f1,
dx2_hat/dt = -T1^2 x1_hat - T1 x2_hat + F_hat + E(eta_meas) u + L2 Delta1 + f2,
dq1/dt = sig(Delta1, alpha), dq2/dt = (L1 - T1) Delta1 + f1. Initial state D2 from the start parameter of
issue 24, as the FMU and the slave: x1_hat = x1_hat0 (default the plant's eta0, so eta_meas(t0) when the plant
starts there), x2_hat = -T1 x1_hat0, q1 = q2 = 0. The gains T1, L1, L2, P1, P2 are the LMI (24)'s
(see UVCosim.Data.NussbaumObserverData).</p>
<p>The sign and fractional-power terms are written without events (inside functions): the observer
is a sliding-mode system, and an event per sign change of Delta1 would stall any integrator. The
Modelica-only parameter smoothing = w &gt; 0 replaces sig(Delta1, p) = sign(Delta1) |Delta1|^p by
Delta1 (Delta1^2 + w^2)^((p - 1)/2) (p = 0: sign(Delta1) by Delta1 / sqrt(Delta1^2 + w^2)), which a stiff
solver integrates quickly; the default w = 0 is the law (and the FMU's). The smoothed
loop approaches the exact one only as w^(1/3) (Delta1 settles where k1 |Delta1|^(1/3) balances the
residual), see docs/modelica.md.
Python slave: uvcosim.controllers.nussbaum_observer.NussbaumObserver.</p>
</html>"));
end NussbaumObserver;
