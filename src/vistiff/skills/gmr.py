"""Gaussian mixture regression on scikit-learn's EM (sEMG paper eqs. 20-26)."""

from __future__ import annotations

import numpy as np

from vistiff.errors import InvalidArgumentError


class GMR:
    """Gaussian mixture regression.

    A full-covariance mixture is fitted by EM (k-means initialisation) on the
    joint samples [x_in, x_out]; :meth:`predict` returns the conditional mean
    and covariance of the output given the input (eqs. 22-26).

    Parameters
    ----------
    n_components : int or "bic"
        Number of Gaussians, or "bic" to select it among ``candidates``.
    candidates : sequence of int
        Component counts tried with "bic".
    seed : int
        Seed of EM's initialisation.
    reg_covar : float
        Added to covariance diagonals for numerical stability.

    Attributes
    ----------
    priors_ : (K,) array
    means_ : (K, d_in + d_out) array
    covariances_ : (K, d_in + d_out, d_in + d_out) array
        Joint parameters, input dimensions first.
    """

    def __init__(self, n_components: int | str = 5, candidates=range(1, 11), seed: int = 0,
                 reg_covar: float = 1e-6) -> None:
        if n_components != "bic" and (isinstance(n_components, bool)
                                      or not isinstance(n_components, int) or n_components < 1):
            raise InvalidArgumentError(
                f"n_components must be a positive integer or 'bic', got {n_components!r}")
        self.n_components, self.candidates = n_components, list(candidates)
        self.seed, self.reg_covar = seed, reg_covar

    @staticmethod
    def _as_2d(name: str, x: np.ndarray) -> np.ndarray:
        a = np.asarray(x, dtype=np.float64)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2:
            raise InvalidArgumentError(f"{name} must be (N,) or (N, d), got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise InvalidArgumentError(f"{name} holds NaN or inf")
        return a

    def fit(self, x_in: np.ndarray, x_out: np.ndarray) -> GMR:
        """Fit on N samples: inputs (N,) or (N, d_in), outputs (N,) or (N, d_out)."""
        xi, xo = self._as_2d("x_in", x_in), self._as_2d("x_out", x_out)
        if xi.shape[0] != xo.shape[0]:
            raise InvalidArgumentError(
                f"x_in and x_out must have as many samples, got {xi.shape[0]} and {xo.shape[0]}")
        data = np.hstack((xi, xo))
        counts = self.candidates if self.n_components == "bic" else [self.n_components]
        if data.shape[0] < max(counts):
            raise InvalidArgumentError(
                f"{data.shape[0]} samples are fewer than the {max(counts)} Gaussians asked for")
        # scikit-learn takes most of `import vistiff` (about 2 s); only fitting needs it.
        from sklearn.mixture import GaussianMixture

        best, best_bic = None, np.inf
        for k in counts:
            gm = GaussianMixture(k, covariance_type="full", init_params="kmeans",
                                 random_state=self.seed, reg_covar=self.reg_covar,
                                 max_iter=500).fit(data)
            bic = gm.bic(data) if len(counts) > 1 else 0.0
            if bic < best_bic:
                best, best_bic = gm, bic
        self.mixture_ = best
        self.d_in = xi.shape[1]
        self.priors_ = best.weights_.copy()
        self.means_ = best.means_.copy()
        self.covariances_ = best.covariances_.copy()
        self._prepare()
        return self

    @classmethod
    def from_parameters(cls, d_in: int, priors: np.ndarray, means: np.ndarray,
                        covariances: np.ndarray, **options: object) -> GMR:
        """A GMR ready to predict from a fitted model's parameters (e.g. a skill file's).

        Parameters
        ----------
        d_in : int
            Input dimension; the rest of each Gaussian is the output.
        priors : (K,) array
            Mixture weights (positive).
        means : (K, D) array
            Joint means over [input, output].
        covariances : (K, D, D) array
            Joint covariances (SPD).
        **options
            The constructor's options (``n_components``, ``candidates``, ``seed``,
            ``reg_covar``), kept for the record.
        """
        gmr = cls(**options)
        gmr.d_in = d_in
        gmr.priors_, gmr.means_, gmr.covariances_ = priors, means, covariances
        gmr._prepare()
        return gmr

    def _prepare(self) -> None:
        d = self.d_in
        sii = self.covariances_[:, :d, :d]
        self._sii_inv = np.linalg.inv(sii)
        self._log_norm = (np.log(self.priors_) - 0.5 * np.linalg.slogdet(sii)[1]
                          - 0.5 * d * np.log(2 * np.pi))
        soi = self.covariances_[:, d:, :d]
        self._gain = soi @ self._sii_inv  # Σ_OI Σ_II⁻¹, (K, d_out, d_in)
        self._cond_cov = self.covariances_[:, d:, d:] - self._gain @ self.covariances_[:, :d, d:]

    def predict(self, x_in: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Conditional mean (M, d_out) and covariance (M, d_out, d_out) at M query inputs."""
        if not hasattr(self, "means_"):
            raise InvalidArgumentError("predict needs a fitted GMR: call fit() first")
        xi = self._as_2d("x_in", x_in)
        d = self.d_in
        if xi.shape[1] != d:
            raise InvalidArgumentError(f"x_in must have {d} input dimension(s), got {xi.shape[1]}")
        diff = xi[:, None, :] - self.means_[None, :, :d]  # (M, K, d_in)
        maha = np.einsum("mki,kij,mkj->mk", diff, self._sii_inv, diff)
        logw = self._log_norm[None, :] - 0.5 * maha
        logw -= logw.max(axis=1, keepdims=True)
        h = np.exp(logw)
        h /= h.sum(axis=1, keepdims=True)  # eq. 24
        mu_k = self.means_[None, :, d:] + np.einsum("koi,mki->mko", self._gain, diff)  # eq. 22
        mean = np.einsum("mk,mko->mo", h, mu_k)  # eq. 25
        second = self._cond_cov[None] + np.einsum("mko,mkp->mkop", mu_k, mu_k)
        cov = np.einsum("mk,mkop->mop", h, second) - np.einsum("mo,mp->mop", mean, mean)  # eq. 26
        return mean, cov
