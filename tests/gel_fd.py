"""The coupled gel tangent against central differences of the residual (shared by the element
tests of one layer and of laminates; FORMULATION F5-F7, F5.1)."""
import numpy as np


def assert_coupled_tangent_matches_fd(asm, pat, x, mu, dt, tol=1e-6):
    """Assemble the (x, mu) tangent of GelAssembler `asm` at (x, mu) and compare each of its
    four blocks (x-x, x-mu, mu-x, mu-mu) with central differences of the residual (steps
    1e-6 mm in x, 30 N mm/mol in mu ~ 1e7): max error <= tol of the block's largest entry."""
    z = np.column_stack([x, mu]).ravel()

    def res(zz):
        zz = zz.reshape(-1, 4)
        return asm.assemble(zz[:, :3], zz[:, 3], dt, False)[0]

    _, K = asm.assemble(x, mu, dt, True)
    Kc = pat.matrix(K).toarray()
    is_mu = np.arange(z.size) % 4 == 3
    h = np.where(is_mu, 30.0, 1e-6)
    Kfd = np.empty_like(Kc)
    for k in range(z.size):
        zp, zm = z.copy(), z.copy()
        zp[k] += h[k]
        zm[k] -= h[k]
        Kfd[:, k] = (res(zp) - res(zm)) / (2 * h[k])
    for rows in (~is_mu, is_mu):
        for cols in (~is_mu, is_mu):
            A, B = Kc[np.ix_(rows, cols)], Kfd[np.ix_(rows, cols)]
            assert np.abs(A - B).max() <= tol * np.abs(B).max()
