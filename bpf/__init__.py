"""bpf — rigid particles in a sliding bi-periodic frame (Lees–Edwards periodicity for FEM).

Reference implementation of Hwang, Hulsen & Meijer, J. Comput. Phys. 194 (2004) 742 and
Chung, Kang & Hwang, Korea-Australia Rheol. J. 17 (2005): inertialess Stokes flow of a Newtonian
fluid in simple shear, Q2/P1-disc elements on a regular quadrilateral mesh, horizontal periodicity
by nodal collocation, vertical sliding periodicity by a mortar method, rigid particles as rings
imposed by point collocation, bulk stress from the Lagrange multipliers.

Equation numbers in docstrings refer to Chung, Kang & Hwang (2005).
"""

__version__ = "0.1.0"
