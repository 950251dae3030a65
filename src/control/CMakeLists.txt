monoalt_module(control SOURCES laws.cpp supervisor.cpp PUBLIC_DEPS monoalt::core)
