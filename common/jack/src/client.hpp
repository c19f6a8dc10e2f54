#pragma once
// What the JACK clients share (midi.cpp, audio.cpp): opening a client on a running server, its
// ports and its activation, each failure a duet::Error naming what failed (the client closed).
#include <jack/jack.h>

#include <string>

namespace duet::jack::detail {

// Never starts a server (JackNoStartServer); sets the process, xrun and shutdown callbacks.
jack_client_t* openClient(const std::string& name, JackProcessCallback process, JackXRunCallback xrun,
                          JackShutdownCallback shutdown, void* self);
jack_port_t* registerPort(jack_client_t*& client, const std::string& clientName, const std::string& port, const char* type,
                          unsigned long flags);
void activate(jack_client_t*& client, const std::string& name);
void connect(jack_client_t* client, const std::string& from, const std::string& to);

}  // namespace duet::jack::detail
