meshae_core_module(spectral DEPS meshae::mesh Spectra::Spectra SuiteSparse::CHOLMOD meshae::lapack Threads::Threads)
