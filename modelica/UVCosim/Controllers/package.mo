within UVCosim;
package Controllers "The controller side of the kit: reference path, state observers, RBF network, region tracking and comparison controllers"
  // Equation numbers are the paper's (Sec. 2-4); D1..D13 and the typo numbers are the decisions and
  // corrections of the kit's spec (docs/algorithm.md), the same as in the Python slaves (controllers/).

  function sig "sig(x, p) = sign(x) |x|^p, element-wise (the paper's [x]^p)"
    input Real x[:];
    input Real p "exponent";
    output Real y[size(x, 1)];
  algorithm
    y := {(if x[i] > 0 then 1.0 else if x[i] < 0 then -1.0 else 0.0) * abs(x[i]) ^ p for i in 1:size(x, 1)};
  end sig;

  function sigSmooth "sig(x, p) = sign(x) |x|^p, or with w > 0 its smoothed form x (x^2 + w^2)^((p - 1)/2) (p = 0: sign(x) ~ x / sqrt(x^2 + w^2))"
    input Real x[:];
    input Real p "exponent (0: the sign function)";
    input Real w "smoothing width (0: exactly sig(x, p), signs(x) for p = 0)";
    output Real y[size(x, 1)];
  algorithm
    // w = 0 is the law itself (and the FMU's); w > 0 replaces the switch (and the infinite slope of
    // |x|^p, p < 1) at x = 0 by a smooth ramp of width w, for a stiff solver's reference run
    y := if w > 0 then {x[i] * (x[i] ^ 2 + w ^ 2) ^ ((p - 1.0) / 2.0) for i in 1:size(x, 1)} else
         {(if x[i] > 0 then 1.0 else if x[i] < 0 then -1.0 else 0.0) * (if p == 0 then 1.0 else abs(x[i]) ^ p) for i in 1:size(x, 1)};
  end sigSmooth;

  function signs "sign(x), element-wise (0 at 0)"
    input Real x[:];
    output Real y[size(x, 1)];
  algorithm
    y := {if x[i] > 0 then 1.0 else if x[i] < 0 then -1.0 else 0.0 for i in 1:size(x, 1)};
  end signs;

  function regionVirtualControl "alpha_c of the proposed controller, eq. (29) with typos 18, 19, the barrier term C of (37) and the guard of spec 6.4"
    input Real eta_meas[6] "measured pose (m, rad)";
    input Real x_d[6] "desired pose";
    input Real x_d_dot[6] "desired pose rate";
    input Real t "time (s): the performance function (51) runs on absolute time";
    input Real T1[6];
    input Real eps1[6];
    input Real rho_0[6];
    input Real rho_inf[6];
    input Real mu_rho[6];
    input Real b1;
    input Real b2;
    input Real l1;
    input Real guard "relative floor of rho - z";
    output Real alpha_c[6];
  protected
    Real e1[6] = eta_meas - x_d;
    Real h[6] = {max(abs(e1[i]) - eps1[i], 0.0) for i in 1:6} "H1 = max(|e1| - eps1, 0) (25)";
    Real s[6] = signs(e1);
    Real decay[6] = (rho_0 - rho_inf) .* exp(-mu_rho * t);
    Real rho[6] = {(decay[i] + rho_inf[i] - eps1[i]) ^ 3 / 6.0 for i in 1:6} "(51) in the z-domain, D7";
    Real rho_dot[6] = {-0.5 * mu_rho[i] * decay[i] * (decay[i] + rho_inf[i] - eps1[i]) ^ 2 for i in 1:6};
    Real z[6] = {h[i] ^ 3 / 6.0 for i in 1:6};
    Real g[6] = {max(rho[i] - z[i], guard * rho[i]) for i in 1:6} "guarded barrier margin";
  algorithm
    // alpha_c = -(1/3)(b1 - rho_dot/rho) H1 sign(e1) + x_d_dot - T1 eta_meas - (1/3) b2 H1 sign(e1) (z/g)^l1 - H2 sign(e1)/g
    alpha_c := {x_d_dot[i] - T1[i] * eta_meas[i] - (b1 - rho_dot[i] / rho[i]) * h[i] * s[i] / 3.0 - b2 * h[i] * s[i] * (z[i] / g[i]) ^ l1 / 3.0 - 0.5 * h[i] ^ 2 * s[i] / g[i] for i in 1:6};
  end regionVirtualControl;

  function rbfCentres "The 54 centres of D4: {-0.5, 0, 0.5}^3 x {0} x {0} x {-0.2, 0.2}, last component fastest"
    output Real mu[54, 6] "centre j in row j (m/s, rad/s)";
  protected
    Real lin[3] = {-0.5, 0.0, 0.5};
    Real yaw[2] = {-0.2, 0.2};
  algorithm
    // itertools.product order: with k = j - 1, the levels are k div 18, (k div 6) mod 3, (k div 2) mod 3, k mod 2
    mu := {{lin[div(j - 1, 18) + 1], lin[mod(div(j - 1, 6), 3) + 1], lin[mod(div(j - 1, 2), 3) + 1], 0.0, 0.0, yaw[mod(j - 1, 2) + 1]} for j in 1:54};
  end rbfCentres;

  function rbfFeatures "Phi(v): Gaussian RBF features of eq. (35), Phi_j = exp(-||v - mu_j||^2 / sigma^2)"
    input Real v[6] "network input (m/s, rad/s)";
    input Real sigma "common width (m/s)";
    output Real phi[54];
  protected
    Real mu[54, 6] = rbfCentres();
  algorithm
    phi := {exp(-sum((v[k] - mu[j, k]) ^ 2 for k in 1:6) / sigma ^ 2) for j in 1:54};
  end rbfFeatures;

  function transposeTimes "J(eta)^T w (eta-frame generalised force -> body-frame force), used by (56)"
    input Real eta[6] "pose (m, rad)";
    input Real w[6];
    output Real y[6];
  protected
    Real R[3, 3] = UVCosim.Functions.rotation(eta[4:6]);
    Real cph = cos(eta[4]);
    Real sph = sin(eta[4]);
    Real cth = cos(eta[5]);
    Real sth = sin(eta[5]);
  algorithm
    // T(Theta)^T: rows of T = [[1, sph tth, cph tth], [0, cph, -sph], [0, sph/cth, cph/cth]] as columns
    y := cat(1, transpose(R) * w[1:3], {w[4],
                                       sph * sth / cth * w[4] + cph * w[5] + sph / cth * w[6],
                                       cph * sth / cth * w[4] - sph * w[5] + cph / cth * w[6]});
  end transposeTimes;

  annotation(Documentation(info = "<html>
<p>The controller-side components of the uvcosim kit as Modelica blocks, with the names, parameters,
defaults and units of the kit's controller FMUs and Python slaves (their parameters come from the generated
records in <a href=\"modelica://UVCosim.Data\">UVCosim.Data</a>, which each block extends).
Every block is the continuous-time law; the kit's slaves integrate the same equations with RK4 and
inputs held over a communication step.</p>
</html>"));
end Controllers;
