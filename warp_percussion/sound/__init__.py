"""Layer 3: the sound of the strikes: modal synthesis of the drum head, batched over variants."""
