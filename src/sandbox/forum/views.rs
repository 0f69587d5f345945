//! The forum's HTML.

use super::data::{Comment, Post, SUBFORUMS, Subforum};
use crate::sandbox::layout::{Esc, Pager, html, notice, options, query};
use crate::sandbox::suggest;
use crate::sandbox::web::{Visitor, account_links};

pub struct PostView<'a> {
    pub post: &'a Post,
    pub score: i64,
    pub my_vote: i8,
    pub comments: usize,
}

pub struct CommentView<'a> {
    pub comment: &'a Comment,
    pub score: i64,
    pub my_vote: i8,
}

pub fn header(visitor: &Visitor) -> String {
    let mut out = String::from(
        r#"<nav class="main-nav" aria-label="Main"><div class="menu"><button type="button" class="menu-button" aria-haspopup="true" aria-expanded="false">Subforums ▾</button><ul class="menu-list">"#,
    );
    for s in SUBFORUMS {
        html!(
            out,
            r#"<li><a href="/f/{}">{}</a></li>"#,
            s.slug,
            Esc(s.name)
        );
    }
    html!(
        out,
        r#"</ul></div><a href="/submit">Create post</a></nav><form class="search" role="search" method="get" action="/search"><label for="q" class="sr-only">Search posts</label><input id="q" name="q" type="search" placeholder="Search posts" {}><button type="submit" class="primary">Search</button>{}</form>"#,
        suggest::input_attrs("q-suggestions"),
        suggest::list("q-suggestions"),
    );
    let me = match &visitor.user {
        Some(u) => format!(r#"<a href="/u/{}">My profile</a>"#, Esc(u)),
        None => String::new(),
    };
    out.push_str(&account_links(visitor, &me));
    out
}

/// Up and down arrows: icon-only buttons named by aria-label, pressed state shown.
fn vote_box(action: &str, score: i64, mine: i8, next: &str, label: &str) -> String {
    let mut out = String::from(r#"<div class="votes">"#);
    for (dir, arrow, name, on) in [
        ("up", "▲", "Upvote", mine > 0),
        ("down", "▼", "Downvote", mine < 0),
    ] {
        html!(
            out,
            r#"<form method="post" action="{action}"><input type="hidden" name="dir" value="{dir}"><input type="hidden" name="next" value="{next}"><button type="submit" class="vote {dir}{on}" aria-label="{name} {label}" aria-pressed="{pressed}">{arrow}</button></form>"#,
            action = Esc(action),
            next = Esc(next),
            on = if on { " on" } else { "" },
            label = Esc(label),
            pressed = on,
        );
        if dir == "up" {
            html!(
                out,
                r#"<span class="score" aria-label="{score} points">{score}</span>"#
            );
        }
    }
    out.push_str("</div>");
    out
}

/// A post in a list. Each row is an anchor (`#p{id}`) and its arrows come back to it, so after
/// voting on a post far down a list the page opens where the post is, not at the top.
fn post_row(v: &PostView, next: &str) -> String {
    let p = v.post;
    let sf = p.subforum();
    format!(
        r#"<article class="post-row" id="p{id}">{votes}<div><a class="post-title" href="/post/{id}">{title}</a><div class="meta"><a href="/f/{slug}">{sf}</a> · posted by <a href="/u/{author}">{author}</a> · {date} · <a href="/post/{id}#comments">{n} comment{s}</a></div></div></article>"#,
        votes = vote_box(
            &format!("/post/{}/vote", p.id),
            v.score,
            v.my_vote,
            &format!("{next}#p{}", p.id),
            &p.title
        ),
        id = p.id,
        title = Esc(&p.title),
        slug = sf.slug,
        sf = Esc(sf.name),
        author = Esc(&p.author),
        date = p.date.pretty(),
        n = v.comments,
        s = if v.comments == 1 { "" } else { "s" },
    )
}

pub fn home(counts: &[usize], top: &[PostView], here: &str) -> String {
    let mut out = String::from(
        r#"<h1>Threadline</h1><p class="muted">Conversations about everything, sorted by people like you.</p><h2>Subforums</h2><div class="subforums">"#,
    );
    for (s, n) in SUBFORUMS.iter().zip(counts) {
        html!(
            out,
            r#"<a class="card" href="/f/{}"><h3>{}</h3><p class="muted">{}</p><p class="meta">{n} posts</p></a>"#,
            s.slug,
            Esc(s.name),
            Esc(s.about)
        );
    }
    out.push_str("</div><h2>Popular right now</h2>");
    for v in top {
        out.push_str(&post_row(v, here));
    }
    out
}

pub fn subforum(
    sf: &Subforum,
    posts: &[PostView],
    pager: &Pager,
    sort: &str,
    here: &str,
) -> String {
    let mut out = String::new();
    html!(
        out,
        r#"<div class="row" style="justify-content:space-between"><div><h1>{}</h1><p class="muted">{}</p></div><a class="button primary" href="/submit?f={}">Create post</a></div><nav class="tabs" aria-label="Sort posts">"#,
        Esc(sf.name),
        Esc(sf.about),
        sf.slug
    );
    for (k, label) in [("hot", "Hot"), ("new", "New"), ("top", "Top")] {
        let cur = if k == sort {
            r#" aria-current="page""#
        } else {
            ""
        };
        let q = if k == "hot" {
            String::new()
        } else {
            format!("?sort={k}")
        };
        html!(out, r#"<a href="/f/{}{q}"{cur}>{label}</a>"#, sf.slug);
    }
    out.push_str("</nav>");
    html!(out, r#"<p class="muted">{}</p>"#, pager.summary());
    for v in posts {
        out.push_str(&post_row(v, here));
    }
    out.push_str(&pager.nav(|n| {
        let page = if n > 1 { n.to_string() } else { String::new() };
        format!(
            "/f/{}{}",
            sf.slug,
            query(&[
                ("sort", if sort == "hot" { "" } else { sort }),
                ("page", &page)
            ])
        )
    }));
    out
}

pub fn search(term: &str, posts: &[PostView], pager: &Pager, here: &str) -> String {
    let mut out = String::new();
    html!(
        out,
        "<h1>Search results for “{}”</h1><p class=\"muted\">{}</p>",
        Esc(term),
        pager.summary()
    );
    if posts.is_empty() {
        out.push_str(r#"<p class="notice info">No posts match.</p>"#);
    }
    for v in posts {
        out.push_str(&post_row(v, here));
    }
    out.push_str(
        &pager.nav(|n| format!("/search{}", query(&[("q", term), ("page", &n.to_string())]))),
    );
    out
}

pub fn post(
    v: &PostView,
    comments: &[CommentView],
    visitor: &Visitor,
    flash: Option<&str>,
) -> String {
    let p = v.post;
    let sf = p.subforum();
    let here = format!("/post/{}", p.id);
    let mut out = String::new();
    html!(
        out,
        r#"<nav class="breadcrumbs" aria-label="Breadcrumb"><ol><li><a href="/">Home</a></li><li><a href="/f/{}">{}</a></li><li aria-current="page">Post {}</li></ol></nav>"#,
        sf.slug,
        Esc(sf.name),
        p.id
    );
    if let Some(f) = flash {
        out.push_str(&notice("ok", f));
    }
    html!(
        out,
        r#"<article class="post-row" aria-labelledby="post-title">{votes}<div><h1 id="post-title">{title}</h1><div class="meta">posted by <a href="/u/{author}">{author}</a> in <a href="/f/{slug}">{sf}</a> · {date}</div>"#,
        votes = vote_box(
            &format!("/post/{}/vote", p.id),
            v.score,
            v.my_vote,
            &here,
            &p.title
        ),
        title = Esc(&p.title),
        author = Esc(&p.author),
        slug = sf.slug,
        sf = Esc(sf.name),
        date = p.date.pretty(),
    );
    if !p.body.is_empty() {
        html!(out, r#"<div class="post-body">{}</div>"#, Esc(&p.body));
    }
    if visitor.user.as_deref() == Some(p.author.as_str()) {
        html!(
            out,
            r#"<form method="post" action="/post/{}/delete" data-confirm="Delete your post “{}”? This cannot be undone." data-confirm-label="Delete post" style="margin-top:8px"><button type="submit" class="danger">Delete post</button></form>"#,
            p.id,
            Esc(&p.title)
        );
    }
    out.push_str("</div></article>");
    html!(
        out,
        r#"<section id="comments" aria-labelledby="comments-h"><h2 id="comments-h">{} comment{}</h2>"#,
        comments.len(),
        if comments.len() == 1 { "" } else { "s" }
    );
    if visitor.user.is_some() {
        html!(
            out,
            r#"<form method="post" action="/post/{}/comment" class="stack card"><label for="comment-body">Add a comment</label><textarea id="comment-body" name="body" required maxlength="5000" placeholder="What are your thoughts?"></textarea><div><button type="submit" class="primary">Comment</button></div></form>"#,
            p.id
        );
    } else {
        html!(
            out,
            r#"<p class="card"><a href="/signin?next=/post/{}">Sign in</a> to comment or vote.</p>"#,
            p.id
        );
    }
    for c in comments {
        let cm = c.comment;
        // The honest rough edge: "[–]" is a div acting as a button, with no role or name.
        html!(
            out,
            r#"<div class="comment" id="c{id}">{votes}<div><div class="meta"><div class="collapse-toggle" onclick="this.closest('.comment').classList.toggle('collapsed'); this.textContent = this.textContent === '[–]' ? '[+]' : '[–]'">[–]</div><a href="/u/{author}">{author}</a> · {date}</div><p class="comment-body">{body}</p></div></div>"#,
            id = cm.id,
            votes = vote_box(
                &format!("/comment/{}/vote", cm.id),
                c.score,
                c.my_vote,
                &format!("{here}#c{}", cm.id),
                &format!("comment by {}", cm.author)
            ),
            author = Esc(&cm.author),
            date = cm.date.pretty(),
            body = Esc(&cm.body),
        );
    }
    out.push_str("</section>");
    out
}

pub fn submit_form(chosen: &str) -> String {
    let mut out = String::from(
        r#"<h1>Create a post</h1><form method="post" action="/submit" class="card form-grid"><label for="subforum">Subforum</label><select id="subforum" name="subforum" required><option value="">Choose a subforum</option>"#,
    );
    options(
        &mut out,
        SUBFORUMS.iter().map(|s| (s.slug, s.name)),
        Some(chosen),
    );
    out.push_str(r#"</select><label for="title">Title</label><input id="title" name="title" type="text" required maxlength="200"><label for="body">Text (optional)</label><textarea id="body" name="body" maxlength="20000"></textarea><div class="full"><button type="submit" class="primary">Post</button></div></form>"#);
    out
}

pub fn user(
    name: &str,
    karma: i64,
    posts: &[PostView],
    comments: &[(&Comment, Option<&Post>)],
    here: &str,
) -> String {
    let mut out = String::new();
    html!(
        out,
        r#"<h1>{}</h1><p class="muted">{karma} karma · {} posts</p><h2>Posts</h2>"#,
        Esc(name),
        posts.len()
    );
    if posts.is_empty() {
        out.push_str("<p class=\"muted\">No posts yet.</p>");
    }
    for v in posts {
        out.push_str(&post_row(v, here));
    }
    out.push_str("<h2>Recent comments</h2>");
    if comments.is_empty() {
        out.push_str("<p class=\"muted\">No comments yet.</p>");
    }
    for (c, p) in comments {
        if let Some(p) = p {
            html!(
                out,
                r#"<div class="card" style="margin-bottom:8px"><div class="meta">on <a href="/post/{}#c{}">{}</a> · {}</div><p>{}</p></div>"#,
                p.id,
                c.id,
                Esc(&p.title),
                c.date.pretty(),
                Esc(&c.body)
            );
        }
    }
    out
}
