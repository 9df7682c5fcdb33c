meshae_core_module(spectral DEPS meshae::mesh Spectra::Spectra SuiteSparse::CHOLMOD Threads::Threads)
