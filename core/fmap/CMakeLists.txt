meshae_core_module(fmap DEPS meshae::spectral faiss)
