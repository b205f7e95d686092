"""Layer 1, geometry: Bezier curves (Eqs. 1-5) and B-splines, the curve encodings, end
conditions, poses and wheel kinematics (Eqs. 6-8). Imports nothing of the other layers."""
