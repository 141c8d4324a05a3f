//! Rewrite agglomerate files as this build writes them: the same content,
//! sealed (`h5util::seal`) and with Fletcher-32 checksums on every dataset.
//!
//!     cargo run --release -p data-schema --example reseal -- IN.h5 OUT.h5 [IN.h5 OUT.h5 ...]
//!
//! OUT may be IN (the file is replaced atomically). Each input is read with
//! the full validation of `AgglomerateFile::read`; the content digest is
//! printed before and after and must not change.
use data_schema::AgglomerateFile;
use std::path::Path;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.is_empty() || args.len() % 2 != 0 {
        eprintln!("usage: reseal IN.h5 OUT.h5 [IN.h5 OUT.h5 ...]");
        return ExitCode::from(2);
    }
    for pair in args.chunks(2) {
        let (input, output) = (Path::new(&pair[0]), Path::new(&pair[1]));
        let file = match AgglomerateFile::read(input) {
            Ok(f) => f,
            Err(e) => {
                eprintln!("reseal: {e}");
                return ExitCode::from(2);
            }
        };
        if let Err(e) = file.write(output) {
            eprintln!("reseal: {e}");
            return ExitCode::from(1);
        }
        let again = match AgglomerateFile::read(output) {
            Ok(f) => f,
            Err(e) => {
                eprintln!("reseal: reading back: {e}");
                return ExitCode::from(1);
            }
        };
        if again.digest() != file.digest() || again != file {
            eprintln!("reseal: {} reads back with other content than {}", output.display(), input.display());
            return ExitCode::from(1);
        }
        println!("{} -> {}: {} particles, {} contacts, digest {} (unchanged)", input.display(), output.display(), file.len(), file.contacts.len(), file.digest());
    }
    ExitCode::SUCCESS
}
