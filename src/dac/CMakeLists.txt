monoalt_module(dac SOURCES analog_sink.cpp comedi_sink.cpp open_analog_sink.cpp PUBLIC_DEPS monoalt::control PRIVATE_DEPS PkgConfig::COMEDI)
