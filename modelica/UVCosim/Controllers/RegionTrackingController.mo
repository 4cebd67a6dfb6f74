within UVCosim.Controllers;
block RegionTrackingController "Proposed observer-based region tracking controller, eq. (25)-(29), (36)-(38), (51) (FMU RegionTrackingController)"
  extends UVCosim.Data.RegionTrackingControllerData;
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
  Real alpha_c[6] "virtual control (29)";
  Real C[6] "barrier term H2 sign(e1) / (rho - z) (37), typo 21";
  Real e2[6] "x2_hat - x2c";
  Real v[6] "commanded eta-acceleration (37)";
  Real rho[6] "performance function in the z-domain (51), D7";
  Real rho_dot[6] "its time derivative";
  Real z[6] "H3(e1, eps1) = max(|e1| - eps1, 0)^3 / 6 (25)";
  Real phi[54] "RBF features Phi(x2_hat + T1 x1_hat) (35)";

protected
  constant Real guard = 1e-9 "relative floor of rho - z in the denominators (spec 6.4)";
  parameter Real BpM[8, 6] = if vehicle_model == UVCosim.Types.VehicleModel.truth then vehicle.BpM_truth else vehicle.BpM_nominal "B^+ M (D1)";
  parameter Real s_ff = if ff_sign == UVCosim.Types.FFSign.corrected then 1.0 else -1.0 "D8: +1 corrected, -1 the paper's literal sign";
  Real H1s[6] "H1 sign(e1) (25)";
  Real H2s[6] "H2 sign(e1) (25)";
  Real g[6] "guarded barrier margin max(rho - z, guard rho)";
  Real decay[6];
  discrete Real count(start = 0, fixed = true);

initial equation
  // D5 at the initial operating point of the start parameters (issue 24), as the FMU and the slave:
  // x2c(t0) = alpha_c(eta0, x_d0, x_d_dot0, t0) (= alpha_c(t0) when the plant and the path start there)
  x2c = regionVirtualControl(eta0, x_d0, x_d_dot0, time, T1, eps1, rho_0, rho_inf, mu_rho, b1, b2, l1, guard) "D5";
  W_hat = zeros(6, 54) "D6";
  Xi_hat = 0.0;

equation
  assert(min(T1) > 0 and theta > 0 and b3 > 0 and rho_b > 0 and Gamma1 > 0 and Gamma2 > 0 and beta1 >= 0 and beta2 >= 0 and sigma > 0 and b1 > 0 and b2 > 0 and l1 > 0,
    "RegionTrackingController: need T1, theta, b3, rho_b, Gamma1, Gamma2, sigma, b1, b2, l1 > 0 and beta1, beta2 >= 0 ((3), (27), (29), (35), (37), (38))");
  assert(min(rho_0 - rho_inf) > 0 and min(rho_inf - eps1) > 0 and min(eps1) > 0 and min(mu_rho) > 0,
    "RegionTrackingController: need rho_0 > rho_inf > eps1 > 0 and mu_rho > 0 on every DOF (Sec. 3.2, (51))");
  e1 = eta_meas - x_d;
  // (51) in the z-domain, per DOF (D7): rho(t) = ((rho_0 - rho_inf) exp(-mu_rho t) + rho_inf - eps1)^3 / 6
  decay = (rho_0 - rho_inf) .* exp(-mu_rho * time);
  rho = {(decay[i] + rho_inf[i] - eps1[i]) ^ 3 / 6.0 for i in 1:6};
  rho_dot = {-0.5 * mu_rho[i] * decay[i] * (decay[i] + rho_inf[i] - eps1[i]) ^ 2 for i in 1:6};
  // (25): H_n = max(|e1| - eps1, 0)^n / n!
  H1s = {noEvent(max(abs(e1[i]) - eps1[i], 0.0)) for i in 1:6} .* signs(e1);
  H2s = {0.5 * noEvent(max(abs(e1[i]) - eps1[i], 0.0)) ^ 2 for i in 1:6} .* signs(e1);
  z = {noEvent(max(abs(e1[i]) - eps1[i], 0.0)) ^ 3 / 6.0 for i in 1:6};
  rho_minus_z = rho - z;
  g = {noEvent(max(rho_minus_z[i], guard * rho[i])) for i in 1:6};
  C = H2s ./ g;
  // (29), typos 18, 19: alpha_c = -(1/3)(b1 - rho_dot/rho) H1 sign(e1) + x_d_dot - T1 eta_meas - (1/3) b2 H1 sign(e1) (z/g)^l1 - C
  alpha_c = regionVirtualControl(eta_meas, x_d, x_d_dot, time, T1, eps1, rho_0, rho_inf, mu_rho, b1, b2, l1, guard);
  // command filter (27): theta dx2c/dt = alpha_c - x2c
  der(x2c) = (alpha_c - x2c) / theta;
  e2 = x2_hat - x2c;
  // (35), (36): F_hat = W_hat Phi(x2_hat + T1 x1_hat), one network shared with the observer (D3)
  phi = UVCosim.Controllers.rbfFeatures(x2_hat + T1 .* x1_hat, sigma);
  F_hat = W_hat * phi;
  // (37), D8: v = T1^2 eta_meas + T1 x2_hat + s_ff dx2c/dt - W_hat Phi - C - b3 e2 - Xi_hat tanh(e2/rho_b)
  v = T1 .* T1 .* eta_meas + T1 .* x2_hat + s_ff * (alpha_c - x2c) / theta - F_hat - C - b3 * e2 - Xi_hat * {tanh(e2[i] / rho_b) for i in 1:6};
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
<p>The paper's region tracking controller (37) with the corrected filter sign (D8): per DOF,
H1 = h, H2 = h^2/2, z = h^3/6 with h = max(|e1| - eps1, 0) (25); C = H2 sign(e1) / (rho - z) (37);
alpha_c (29); command filter (27) with x2c(0) = alpha_c(0) (D5); v and u = E(eta_meas)^+ v (37, D1);
adaptive laws (38) with W_hat(0) = 0, Xi_hat(0) = 0 (D6). The barrier guard of spec 6.4 divides by
max(rho - z, 1e-9 rho).</p>
<p>barrier_violations counts the times min(rho - z) falls to 0 or below (an event); the Python slave
and the FMU count the communication points at which it is so. Python slave:
uvcosim.controllers.region_controller.RegionTrackingController (the Theorem 1 start check that slave
makes is not repeated here).</p>
</html>"));
end RegionTrackingController;
