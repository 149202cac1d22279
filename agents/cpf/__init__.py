"""The paper's cooperative path-following controller: adaptive backstepping path following
with current and damping estimation, plus graph-Laplacian coordination (docs/cpf-law.md)."""
