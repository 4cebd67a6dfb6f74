within UVCosim.Controllers;
block ConventionalRegionController "Conventional region tracking controller, eq. (56), D10-D13 (FMU ConventionalRegionController)"
  extends UVCosim.Data.ConventionalRegionControllerData;
  parameter UVCosim.Data.ControllerVehicleData vehicle "vehicle matrices (D1), those the FMU carries";

  UVCosim.Interfaces.RealInput eta_meas[6](unit = {"m", "m", "m", "rad", "rad", "rad"}) "measured pose";
  UVCosim.Interfaces.RealInput nu_hat[6](unit = {"m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"}) "body velocity estimate from the high-gain observer";
  UVCosim.Interfaces.RealInput x_d[6](unit = {"m", "m", "m", "rad", "rad", "rad"}) "desired pose";
  UVCosim.Interfaces.RealInput x_d_dot[6](unit = {"m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"}) "desired pose rate";
  UVCosim.Interfaces.RealOutput u[8](each unit = "N") "thruster forces B^+ tau";
  UVCosim.Interfaces.RealOutput F_hat[6](unit = {"m/s2", "m/s2", "m/s2", "rad/s2", "rad/s2", "rad/s2"}) "J(eta_meas) M^-1 Wc Phi(nu_hat), for the high-gain observer (D11)";
  UVCosim.Interfaces.RealOutput e1[6](unit = {"m", "m", "m", "rad", "rad", "rad"}) "tracking error eta_meas - x_d";
  UVCosim.Interfaces.RealOutput W_hat_norm(unit = "N") "Frobenius norm of Wc";

  Real v_sf[6] "dirty-derivative filter state (D12)";
  Real W_c[6, 54] "body-force network weights (D11)";
  Real gF[6] "potential gradient kappa max(0, (e1^2 - r^2)/2) e1 (56)";
  Real v_s[6] "reference body velocity J(eta_meas)^-1 (x_d_dot - alpha_v gF) (56)";
  Real v_tilde[6] "nu_hat - v_s";
  Real tau[6] "commanded body force (56)";
  Real phi[54] "RBF features Phi(nu_hat) (35)";
  Real body_force[6] "Wc Phi(nu_hat)";

protected
  parameter Real M[6, 6] = if vehicle_model == UVCosim.Types.VehicleModel.truth then vehicle.M_truth else vehicle.M_nominal;
  parameter Real M_inv[6, 6] = if vehicle_model == UVCosim.Types.VehicleModel.truth then vehicle.M_inv_truth else vehicle.M_inv_nominal;
  parameter Real B_pinv[8, 6] = if vehicle_model == UVCosim.Types.VehicleModel.truth then vehicle.B_pinv_truth else vehicle.B_pinv_nominal;
  parameter Real K_d[6] = {kd_over_m * M[i, i] for i in 1:6} "D13: K_d = kd_over_m diag(M)";
  parameter Real K_p[6] = {kp_over_m * M[i, i] for i in 1:6} "D13: K_p = kp_over_m diag(M)";

initial equation
  // D12 at the initial operating point of the start parameters (issue 24), as the FMU and the slave:
  // v_sf(t0) = v_s(eta0, x_d0, x_d_dot0) (= v_s(t0) when the plant and the path start there), no derivative kick
  v_sf = UVCosim.Functions.bodyVelocity(eta0, x_d_dot0 - alpha_v * {kappa[i] * max(0.0, 0.5 * ((eta0[i] - x_d0[i]) ^ 2 - r[i] ^ 2)) * (eta0[i] - x_d0[i]) for i in 1:6}) "D12";
  W_c = zeros(6, 54);

equation
  assert(min(r) > 0 and min(kappa) > 0 and alpha_v > 0 and kd_over_m > 0 and kp_over_m > 0 and theta_v > 0 and Gamma1 > 0 and sigma > 0 and k_s >= 0 and beta1 >= 0,
    "ConventionalRegionController: need r, kappa, alpha_v, kd_over_m, kp_over_m, theta_v, Gamma1, sigma > 0 and k_s, beta1 >= 0 ((56), D11-D13)");
  e1 = eta_meas - x_d;
  gF = {kappa[i] * noEvent(max(0.0, 0.5 * (e1[i] ^ 2 - r[i] ^ 2))) * e1[i] for i in 1:6};
  v_s = UVCosim.Functions.bodyVelocity(eta_meas, x_d_dot - alpha_v * gF);
  der(v_sf) = (v_s - v_sf) / theta_v "D12: v_s_dot ~ (v_s - v_sf) / theta_v";
  v_tilde = nu_hat - v_s;
  phi = UVCosim.Controllers.rbfFeatures(nu_hat, sigma);
  body_force = W_c * phi;
  // (56), D10: tau = -Wc Phi + M v_s_dot - K_d v_tilde - k_s sign(v_tilde) - J^T K_p gF
  tau = -body_force + M * ((v_s - v_sf) / theta_v) - K_d .* v_tilde - k_s * signs(v_tilde) - UVCosim.Controllers.transposeTimes(eta_meas, K_p .* gF);
  u = B_pinv * tau;
  der(W_c) = {{Gamma1 * v_tilde[i] * phi[j] - beta1 * W_c[i, j] for j in 1:54} for i in 1:6} "D11";
  F_hat = UVCosim.Functions.kinematics(eta_meas, M_inv * body_force) "D11";
  W_hat_norm = sqrt(sum(W_c[i, j] ^ 2 for i in 1:6, j in 1:54));
  annotation(Documentation(info = "<html>
<p>The conventional region tracking law (56) with D10 (+M v_s_dot), D11 (own body-force network Wc on
nu_hat, F_hat = J M^-1 Wc Phi for the observer) and D12 (dirty derivative, theta_v). Its gains
r, kappa, alpha_v, K_d, K_p, k_s are the spec's PROPOSALS (D13): the paper gives none.
Python slave: uvcosim.controllers.conventional_region.ConventionalRegionController.</p>
</html>"));
end ConventionalRegionController;
