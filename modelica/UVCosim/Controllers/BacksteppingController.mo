within UVCosim.Controllers;
block BacksteppingController "Observer-based backstepping controller the paper compares with, eq. (54)-(55), (35)-(38) (FMU BacksteppingController)"
  extends UVCosim.Data.BacksteppingControllerData;
  parameter UVCosim.Data.ControllerVehicleData vehicle "vehicle matrices (D1), those the FMU carries";

  UVCosim.Interfaces.RealInput eta_meas[6](unit = {"m", "m", "m", "rad", "rad", "rad"}) "measured pose";
  UVCosim.Interfaces.RealInput x1_hat[6](unit = {"m", "m", "m", "rad", "rad", "rad"}) "observer estimate of x1 = eta";
  UVCosim.Interfaces.RealInput x2_hat[6](unit = {"m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"}) "observer estimate of x2 = eta_dot - T1 eta";
  UVCosim.Interfaces.RealInput x_d[6](unit = {"m", "m", "m", "rad", "rad", "rad"}) "desired pose";
  UVCosim.Interfaces.RealInput x_d_dot[6](unit = {"m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"}) "desired pose rate";
  UVCosim.Interfaces.RealOutput u[8](each unit = "N") "thruster forces E(eta_meas)^+ v";
  UVCosim.Interfaces.RealOutput F_hat[6](unit = {"m/s2", "m/s2", "m/s2", "rad/s2", "rad/s2", "rad/s2"}) "network output W_hat Phi(x2_hat + T1 x1_hat), for the observer (D3)";
  UVCosim.Interfaces.RealOutput e1[6](unit = {"m", "m", "m", "rad", "rad", "rad"}) "tracking error eta_meas - x_d";
  UVCosim.Interfaces.RealOutput rho_minus_z[6](unit = {"m3", "m3", "m3", "rad3", "rad3", "rad3"}) "barrier margin rho(t) - z (unguarded; <= 0: region lost)";
  UVCosim.Interfaces.RealOutput W_hat_norm(unit = "m/s2") "Frobenius norm of W_hat";
  UVCosim.Interfaces.RealOutput Xi_hat(unit = "m/s2") "robust gain estimate Xi_hat (38)";
  UVCosim.Interfaces.RealOutput barrier_violations "number of times some rho - z fell to <= 0 (the slave counts communication points)";
  UVCosim.Interfaces.RealOutput max_phi "largest RBF activation max Phi";

  Real x2c[6] "command filter state (27)";
  Real W_hat[6, 54] "network weights (38)";
  Real alpha_c[6] "virtual control (54)";
  Real C[6] "no barrier term in (54)-(55): zero (kept for the same variable set as the proposed controller)";
  Real e2[6] "x2_hat - x2c";
  Real v[6] "commanded eta-acceleration (55)";
  Real rho[6] "performance function in the z-domain (51), D7 (diagnostic only here)";
  Real rho_dot[6] "its time derivative";
  Real z[6] "H3(e1, eps1) = max(|e1| - eps1, 0)^3 / 6 (25)";
  Real phi[54] "RBF features Phi(x2_hat + T1 x1_hat) (35)";

protected
  parameter Real BpM[8, 6] = if vehicle_model == UVCosim.Types.VehicleModel.truth then vehicle.BpM_truth else vehicle.BpM_nominal "B^+ M (D1)";
  parameter Real s_ff = if ff_sign == UVCosim.Types.FFSign.corrected then 1.0 else -1.0 "D8: +1 corrected, -1 the paper's literal sign";
  Real decay[6];
  discrete Real count(start = 0, fixed = true);

initial equation
  // D5 at the initial operating point of the start parameters (issue 24), as the FMU and the slave:
  // x2c(t0) = alpha_c(eta0, x_d0, x_d_dot0) of (54) (= alpha_c(t0) when the plant and the path start there)
  x2c = -T1 .* eta0 + x_d_dot0 - b1 * (eta0 - x_d0) - b2 * sig(eta0 - x_d0, bs_gamma1) "D5";
  W_hat = zeros(6, 54) "D6";
  Xi_hat = 0.0;

equation
  assert(min(T1) > 0 and theta > 0 and b3 > 0 and rho_b > 0 and Gamma1 > 0 and Gamma2 > 0 and beta1 >= 0 and beta2 >= 0 and sigma > 0 and b1 > 0 and b2 > 0 and b4 > 0 and bs_gamma1 > 0 and bs_gamma1 < 1 and bs_gamma2 > 0 and bs_gamma2 < 1,
    "BacksteppingController: need T1, theta, b3, rho_b, Gamma1, Gamma2, sigma, b1, b2, b4 > 0, bs_gamma1, bs_gamma2 in (0, 1) and beta1, beta2 >= 0 ((3), (35), (38), (54), (55))");
  assert(min(rho_0 - rho_inf) > 0 and min(rho_inf - eps1) > 0 and min(eps1) > 0 and min(mu_rho) > 0,
    "BacksteppingController: need rho_0 > rho_inf > eps1 > 0 and mu_rho > 0 on every DOF (Sec. 3.2, (51))");
  e1 = eta_meas - x_d;
  // (51) in the z-domain, per DOF (D7): rho(t) = ((rho_0 - rho_inf) exp(-mu_rho t) + rho_inf - eps1)^3 / 6
  decay = (rho_0 - rho_inf) .* exp(-mu_rho * time);
  rho = {(decay[i] + rho_inf[i] - eps1[i]) ^ 3 / 6.0 for i in 1:6};
  rho_dot = {-0.5 * mu_rho[i] * decay[i] * (decay[i] + rho_inf[i] - eps1[i]) ^ 2 for i in 1:6};
  // diagnostics only ((54) has no barrier): z = max(|e1| - eps1, 0)^3 / 6 against the same rho
  z = {noEvent(max(abs(e1[i]) - eps1[i], 0.0)) ^ 3 / 6.0 for i in 1:6};
  rho_minus_z = rho - z;
  C = zeros(6);
  // (54): alpha_c = -T1 eta_meas + x_d_dot - b1 e1 - b2 sig(e1, bs_gamma1)
  alpha_c = -T1 .* eta_meas + x_d_dot - b1 * e1 - b2 * sig(e1, bs_gamma1);
  // command filter (54): theta dx2c/dt = alpha_c - x2c
  der(x2c) = (alpha_c - x2c) / theta;
  e2 = x2_hat - x2c;
  // (35), (36): F_hat = W_hat Phi(x2_hat + T1 x1_hat), one network shared with the observer (D3)
  phi = UVCosim.Controllers.rbfFeatures(x2_hat + T1 .* x1_hat, sigma);
  F_hat = W_hat * phi;
  // (55), D9, D8: v = T1^2 eta_meas + T1 x2_hat + s_ff dx2c/dt - W_hat Phi - b3 e2 - b4 sig(e2, bs_gamma2) - Xi_hat tanh(e2/rho_b)
  v = T1 .* T1 .* eta_meas + T1 .* x2_hat + s_ff * (alpha_c - x2c) / theta - F_hat - b3 * e2 - b4 * sig(e2, bs_gamma2) - Xi_hat * {tanh(e2[i] / rho_b) for i in 1:6};
  // u = E(eta_meas)^+ v = B^+ M J(eta_meas)^-1 v (D1)
  u = BpM * UVCosim.Functions.bodyVelocity(eta_meas, v);
  // adaptive laws (38), typos 23, 25: dW/dt = Gamma1 e2 Phi^T - beta1 W, dXi/dt = Gamma2 e2^T tanh(e2/rho_b) - beta2 Xi
  der(W_hat) = {{Gamma1 * e2[i] * phi[j] - beta1 * W_hat[i, j] for j in 1:54} for i in 1:6};
  der(Xi_hat) = Gamma2 * sum(e2[i] * tanh(e2[i] / rho_b) for i in 1:6) - beta2 * Xi_hat;
  W_hat_norm = sqrt(sum(W_hat[i, j] ^ 2 for i in 1:6, j in 1:54));
  max_phi = max(phi);
  when min(rho_minus_z) <= 0 then
    count = pre(count) + 1;
  end when;
  barrier_violations = count;
  annotation(Documentation(info = "<html>
<p>The observer-based backstepping controller (54)-(55) with the corrected filter sign (D8) and
(55)'s -b3 e2 b4 [e2]^gamma2 read as -b3 e2 - b4 sig(e2, gamma2) (D9): alpha_c = -T1 eta_meas + x_d_dot
- b1 e1 - b2 sig(e1, bs_gamma1); the command filter, the network, the adaptive laws (38) and
u = E(eta_meas)^+ v as in RegionTrackingController. rho_minus_z and barrier_violations are diagnostics
with the same performance function (this law does not use it). Python slave:
uvcosim.controllers.backstepping.BacksteppingController.</p>
</html>"));
end BacksteppingController;
