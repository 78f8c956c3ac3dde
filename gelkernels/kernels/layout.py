"""Packed layouts shared by the kernels and the Python side (docs/architecture.md, "Kernels").

Named index constants instead of bare numbers: the neutral kernel sources, the assembler and
the tests read them from here, so a layout change is a change in this file.

Packed derivatives (FORMULATION F4): a matrix whose row GRAD holds the gradient of a scalar
function and whose rows HESS + i hold row i of its Hessian.

* point-law variables y = (g11, g22, g12, phi): index Y_G + (0, 1, 2) and Y_PHI; a point law
  returns a (1 + NY) x NY packed matrix (mat54);
* thickness-integrated variables (q, phi) = (a11, a22, a12, b11, b22, b12, phi_0 .. phi_{L-1}):
  Q_A + (0, 1, 2), Q_B + (0, 1, 2) (the NQS strain variables) and Q_PHI + l for the polymer
  fraction of layer l of a laminate of L layers (FORMULATION F4.1; L = NL, a constant of the
  kernel set); the integral returns a (1 + NQS + L) x (NQS + L) packed matrix (qmat);
* material parameters per quadrature point and layer, prm[e, g, l * NPRM + PRM_*] (every law
  reads the slots it needs; the materials module fills them, gelkernels/model/materials.py;
  one layer: prm[e, g, PRM_*]):
  PRM_MOD   shear modulus G of the dry network (neo-Hookean, gel, Gent, Mooney-Rivlin) or
            Young's modulus E (Saint Venant-Kirchhoff) [MPa]
  PRM_AUX   second law parameter: Poisson ratio (SVK), J_m (Gent), C01/(C10 + C01) (Mooney-Rivlin)
  PRM_CHI   Flory-Huggins chi
  PRM_RT    R theta [N mm/mol]
  PRM_OMEGA solvent molar volume Omega [mm^3/mol]
  PRM_TD    dry thickness T_d [mm] (of the layer; the laminate's T_d is their sum)
  PRM_DIFF  solvent diffusivity D [mm^2/s]
* the point frame of a quadrature point (element.point_frame, a NPF x 3 matrix): rows 0..4 the
  current a_1, a_2, a_1,1, a_2,2, a_1,2; PF_N the unit normal; PF_A the metric (a11, a22, a12);
  PF_B the curvature (b11, b22, b12); PF_AH, PF_BH the dry reference metric and curvature;
  PF_S (j = |a_1 x a_2|, dry area weight w, 1/j);
* the thickness geometry of a laminate's layer l (thickness.layer_geometry, a L x NLG matrix):
  LG_TSW its swollen thickness t_l lambda_l, LG_DT, LG_DDT the first two phi_l-derivatives of
  it, LG_ZC the current position z of its centre, LG_ZETA the dry position zeta of its centre,
  LG_DLAM, LG_DDLAM the first two derivatives of lambda_l = phi_l^(-1/3);
* a point state row (point kernels): (a, b, A_hat, B_hat, phi_0, mu, phi_1 .. phi_{L-1}) at ST_A,
  ST_B, ST_AH, ST_BH, ST_PHI, ST_MU and NST + l - 1 for layer l >= 1 of a laminate: NST + L - 1
  columns (NST for one layer).
"""
GRAD = 0
HESS = 1

Y_G = 0
Y_PHI = 3
NY = 4

Q_A = 0
Q_B = 3
NQS = 6
Q_PHI = 6

PRM_MOD = 0
PRM_AUX = 1
PRM_CHI = 2
PRM_RT = 3
PRM_OMEGA = 4
PRM_TD = 5
PRM_DIFF = 6
NPRM = 7

ST_A = 0
ST_B = 3
ST_AH = 6
ST_BH = 9
ST_PHI = 12
ST_MU = 13
NST = 14

LG_TSW = 0
LG_DT = 1
LG_DDT = 2
LG_ZC = 3
LG_ZETA = 4
LG_DLAM = 5
LG_DDLAM = 6
NLG = 7

PF_N = 5
PF_A = 6
PF_B = 7
PF_AH = 8
PF_BH = 9
PF_S = 10
NPF = 11
