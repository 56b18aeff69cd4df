//! Ingest: the receivers. Captures (pcap/pcapng) and live UDP sockets enter here and leave
//! as datagrams with their receive time; everything after this is shared by live and replay.
