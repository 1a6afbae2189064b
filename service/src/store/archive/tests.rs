//! The archive's records against a real (in-memory) SQLite: eviction by the quota with the
//! pins it frees, listing filters and paging, audited deletion, orphan files.

use super::*;
use crate::store::Store;

fn template(name: &str, content: &[u8]) -> StoredTemplate {
    StoredTemplate {
        name: name.into(),
        description: String::new(),
        image_png: content.to_vec(),
        rect: [1, 2, 3, 4],
        source_size: [10, 10],
        sha256: audit::sha256_hex(content),
        created_at_ms: 1,
    }
}

fn record(id: i64, frame_bytes: u64, template: &StoredTemplate) -> ArchivedResult {
    ArchivedResult {
        result_id: id,
        task: if id % 2 == 0 { "even" } else { "odd" }.into(),
        version: 1,
        passed: id % 3 != 0,
        inspected_at_ms: id,
        response: vec![0; 10],
        document_sha256: audit::sha256_hex(b"doc"),
        template_hashes: BTreeMap::from([(template.name.clone(), template.sha256.clone())]),
        frame_file: format!("{id}.png"),
        frame_bytes,
        frame_sha256: format!("sha{id}"),
        width: 4,
        height: 3,
        build: "test".into(),
        settings: "threads=1".into(),
        archived_at_ms: id,
        label: format!("serial-{}", id % 4),
    }
}

fn pinned(template: &StoredTemplate) -> Pinned {
    Pinned {
        document: "doc".into(),
        templates: vec![template.clone()],
    }
}

#[test]
fn the_oldest_records_make_room_and_their_pins_go_with_the_last_of_them() {
    let store = Store::in_memory().unwrap();
    let (old, new) = (template("t", b"old"), template("t", b"new"));
    store
        .with(|connection| {
            for id in 1..=3 {
                let added = add(connection, &record(id, 90, &old), &pinned(&old), 300)?;
                assert!(added.stored && added.evicted.is_empty());
            }
            // 4 × 100 bytes into 300: the oldest goes.
            let added = add(connection, &record(4, 90, &new), &pinned(&new), 300)?;
            assert_eq!(added.evicted, ["1.png"]);
            assert_eq!(bytes(connection)?, 300);
            // The old content is still pinned by records 2 and 3.
            let two = get(connection, 2)?.unwrap();
            assert_eq!(pinned_of(connection, &two), b"old");
            add(connection, &record(5, 90, &new), &pinned(&new), 300)?;
            add(connection, &record(6, 90, &new), &pinned(&new), 300)?;
            let left: u32 =
                connection.query_row("SELECT COUNT(*) FROM archive_template", [], |row| {
                    row.get(0)
                })?;
            assert_eq!(left, 1, "only the new content is still named");
            // A record larger than the whole quota is not stored and evicts nothing.
            let huge = add(connection, &record(7, 1000, &new), &pinned(&new), 300)?;
            assert_eq!(huge, Added::default());
            assert_eq!(bytes(connection)?, 300);
            Ok(())
        })
        .unwrap();
}

fn pinned_of(connection: &Connection, record: &ArchivedResult) -> Vec<u8> {
    super::pinned(connection, record).unwrap().templates[0]
        .image_png
        .clone()
}

#[test]
fn records_are_listed_newest_first_by_task_and_verdict_and_deleted_with_an_audit_row() {
    let store = Store::in_memory().unwrap();
    let t = template("t", b"t");
    store
        .with(|connection| {
            for id in 1..=9 {
                add(connection, &record(id, 10, &t), &pinned(&t), 10_000)?;
            }
            let all = |query: Query| {
                list(connection, &query).map(|(records, total)| {
                    (
                        records.iter().map(|r| r.result_id).collect::<Vec<_>>(),
                        total,
                    )
                })
            };
            assert_eq!(
                all(Query {
                    limit: 3,
                    ..Query::default()
                })?,
                (vec![9, 8, 7], 9)
            );
            assert_eq!(
                all(Query {
                    task: "odd".into(),
                    limit: 10,
                    passed: Some(false),
                    ..Query::default()
                })?,
                (vec![9, 3], 2)
            );
            assert_eq!(
                all(Query {
                    limit: 2,
                    offset: 1,
                    before_id: Some(8),
                    ..Query::default()
                })?,
                (vec![6, 5], 7)
            );
            assert_eq!(
                all(Query {
                    limit: 10,
                    label: "serial-1".into(),
                    ..Query::default()
                })?,
                (vec![9, 5, 1], 3)
            );
            let before = audit::records(connection, 0, 100)?.len();
            let files = remove(connection, "even", 6, &Actor::server())?;
            assert_eq!(files, ["2.png", "4.png", "6.png"]);
            assert_eq!(audit::records(connection, 0, 100)?.len(), before + 1);
            // Nothing matched: nothing written.
            assert!(remove(connection, "even", 6, &Actor::server())?.is_empty());
            assert_eq!(audit::records(connection, 0, 100)?.len(), before + 1);
            assert_eq!(
                orphans(connection, &["2.png".into(), "8.png".into()])?,
                ["2.png"]
            );
            Ok(())
        })
        .unwrap();
}
