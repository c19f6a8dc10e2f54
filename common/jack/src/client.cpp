#include "client.hpp"

#include <cerrno>
#include <cstdlib>

#include "common/error.hpp"

namespace duet::jack::detail {

jack_client_t* openClient(const std::string& name, JackProcessCallback process, JackXRunCallback xrun,
                          JackShutdownCallback shutdown, void* self) {
  jack_status_t status{};
  jack_client_t* c = jack_client_open(name.c_str(), JackNoStartServer, &status);
  if (!c) {
    const char* server = std::getenv("JACK_DEFAULT_SERVER");
    throw duet::Error(std::string("no JACK server to connect to (") + (server ? std::string("server '") + server + "'" : "the default server") +
                      "): start one (jackd -d alsa, or -d dummy for a test)");
  }
  jack_set_process_callback(c, process, self);
  jack_set_xrun_callback(c, xrun, self);
  jack_on_shutdown(c, shutdown, self);
  return c;
}

jack_port_t* registerPort(jack_client_t*& client, const std::string& clientName, const std::string& port, const char* type,
                          unsigned long flags) {
  jack_port_t* p = jack_port_register(client, port.c_str(), type, flags, 0);
  if (!p) {
    jack_client_close(client);
    client = nullptr;
    throw duet::Error("JACK: cannot register the port '" + clientName + ":" + port + "'");
  }
  return p;
}

void activate(jack_client_t*& client, const std::string& name) {
  if (jack_activate(client) == 0) return;
  jack_client_close(client);
  client = nullptr;
  throw duet::Error("JACK: cannot activate the client '" + name + "'");
}

void connect(jack_client_t* client, const std::string& from, const std::string& to) {
  const int rc = jack_connect(client, from.c_str(), to.c_str());
  if (rc != 0 && rc != EEXIST)
    throw duet::Error("JACK: cannot connect '" + from + "' to '" + to + "' (is the port's name right? jack_lsp lists them)");
}

}  // namespace duet::jack::detail
