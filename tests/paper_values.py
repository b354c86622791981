"""Numbers quoted from the paper (Yin et al., J. Aircraft 2017, Table 1) and from
../shared/MODEL-NOTES.md, used by the tests as the independent reference.  The model itself
reads its geometry from urdf/mlg.urdf only."""
import math

TABLE1 = dict(
    l1=1.9224, l2=0.7575, l3=1.1434, l4=0.3184, l5=0.5115,
    m1=1300.278, m2=73.197, m3=69.296, m4=10.492, m5=7.788,
    beta24=math.radians(18.37), l24=0.3717, C=0.7971,
    k=6000.0, l_u=0.34, s_u=0.2, s_l=0.225, u_u=0.1, u_l=0.03,
    A=(0.1531, 1.2078, 0.2933), B0=(-0.6717, 0.1318, 1.6257), H0=(-0.1132, 0.0222, 0.2739),
)

# MODEL-NOTES, "exact 3-D points" column of the probe table
EXACT_PROBE = dict(
    straight_theta1_deg=-0.0009,
    overcentre_at_straight_deg=16.7,
    overcentre_at_theta1_zero_deg=20.0,
)
